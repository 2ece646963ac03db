"""rigval's pytest plugin (entry point `pytest11: rigval`): the fixtures `rig_replay` and
`rigval_reference`, and the option `--rigval-update-refs`."""

from pathlib import Path

import pytest

from rigval.testing import context
from rigval.testing.references import REFERENCES_DIR, Reference

UPDATE_OPTION = "--rigval-update-refs"
_UPDATED = pytest.StashKey[list]()


def pytest_addoption(parser: pytest.Parser) -> None:
    group = parser.getgroup("rigval", "rigval: replay recordings to the code under test")
    group.addoption(UPDATE_OPTION, action="store_true", default=False,
                    help="rewrite the references the tests ask for (rigval_reference) from "
                         "what they capture, instead of comparing with them")


def pytest_configure(config: pytest.Config) -> None:
    config.stash[_UPDATED] = []


@pytest.fixture(autouse=True)
def _rigval_test_context(request: pytest.FixtureRequest):
    """Tell rigval.testing.compare() where this test's report goes (asked for lazily)."""
    token = context.CURRENT.set(context.TestContext(
        tmp_dir=lambda: request.getfixturevalue("tmp_path"),
        record_property=lambda name, value: request.getfixturevalue("record_property")(
            name, value)))
    yield
    context.CURRENT.reset(token)


@pytest.fixture
def rig_replay(request: pytest.FixtureRequest, tmp_path: Path):
    """`rig_replay(path_or_session, *, speed=1.0, lockstep=False, buses=None, start_s=0,
    end_s=None) -> Replay` on a channel private to this test; closed after it."""
    replays: list = []

    def open_replay(path_or_session, *, speed: float = 1.0, lockstep: bool = False,
                    buses=None, start_s: float = 0.0, end_s: float | None = None,
                    **options):
        from rigval.testing.replay import Replay

        out = tmp_path / (f"replay-{len(replays) + 1}" if replays else "replay")
        out.mkdir(exist_ok=True)
        replay = Replay(path_or_session, out_dir=out, speed=speed, lockstep=lockstep,
                        buses=buses, start_s=start_s, end_s=end_s, **options)
        replays.append(replay)
        return replay

    yield open_replay
    for replay in replays:
        replay.close()


@pytest.fixture
def rigval_reference(request: pytest.FixtureRequest):
    """`rigval_reference(name) -> Reference` under `references/` next to the test file."""
    update = request.config.getoption(UPDATE_OPTION)
    asked: list[Reference] = []

    def reference(name: str) -> Reference:
        ref = Reference(name, Path(request.path).parent / REFERENCES_DIR, update=update)
        asked.append(ref)
        return ref

    yield reference
    request.config.stash[_UPDATED].extend(str(r.path) for r in asked if r.updated)


def pytest_terminal_summary(terminalreporter, exitstatus, config: pytest.Config) -> None:
    updated = config.stash.get(_UPDATED, [])
    if updated:
        terminalreporter.write_sep("-", f"rigval: {len(updated)} reference(s) rewritten")
        for path in updated:
            terminalreporter.write_line(path)
