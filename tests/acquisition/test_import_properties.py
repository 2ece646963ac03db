"""Property-based: whatever DBC text or candump/ASC lines come in (rig.dbc and a real trace
mutated line by line, or random text in their grammar), the DBC loader and the import raise
nothing but RigvalError. A quick budget runs in the normal suite, a large one under slow."""

import tempfile
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from rigval.acquisition.dbc import load_dbc_text, rig_dbc_path
from rigval.acquisition.interchange.export_frames import write_frames
from rigval.acquisition.interchange.import_frames import import_file
from rigval.base.errors import RigvalError
from tests.acquisition.format_suite import random_frames

RIG_DBC_LINES = rig_dbc_path().read_text().splitlines()
BUDGETS = [pytest.param(50, id="quick"),  # 50 + 25 + 2 x 25 examples in the normal suite
           pytest.param(1000, id="many", marks=pytest.mark.fuzz)]
DBC_TOKENS = ["VERSION", '""', "BU_:", "BO_", "SG_", "BA_DEF_", "BA_", "VAL_", "CM_",
              "SIG_VALTYPE_", "BO_TX_BU_", "NS_", ":", "|", "@1+", "@0-", "@1-", "(", ")", "[",
              "]", ",", ";", "M", "m0", "m1", "m1M", '"', "\n", "X", "MCU", "Vector__XXX",
              "0", "8", "64", "-1", "2147483648", "4294967295", "1e308", "nan"]
CANDUMP_TOKENS = ["(", ")", "#", "##", "R", "can0", "vcan1", "102", "1FFFFFFF", "7FF",
                  "0011223344556677", "1.5", "-3", "\n", " ", "."]
ASC_TOKENS = ["date", "base", "hex", "timestamps", "absolute", "Begin", "Triggerblock",
              "End", "CANFD", "Rx", "Tx", "d", "r", "1", "102", "1FFFFFFFx", "8", "64", "FF",
              "0.001000", "ErrorFrame", "Mon Dec 15 10:00:00.000 am 2026", "\n", " ", "//"]
SETTINGS = dict(deadline=None, suppress_health_check=[HealthCheck.too_slow,
                                                     HealthCheck.data_too_large])


def _trace_lines(key: str) -> list[str]:
    """A short real trace of rig-like frames (all kinds the format holds), as text lines."""
    frames = random_frames(12, seed=3, remote=False, error=False, min_step_ns=2_000)
    frames.arbitration_id[:6] = [0x101, 0x102, 0x103, 0x201, 0x301, 0x311]
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / f"t.{key}"
        write_frames(path, frames, key)
        return path.read_text().splitlines()


TRACES = {key: _trace_lines(key) for key in ("log", "asc")}


@st.composite
def mutated(draw, lines: list[str]) -> str:
    """`lines` with a few random edits: a line deleted, duplicated, truncated, swapped, a
    character or a number replaced, random text inserted."""
    lines = list(lines)
    for _ in range(draw(st.integers(1, 4))):
        i = draw(st.integers(0, max(len(lines) - 1, 0)))
        op = draw(st.sampled_from(["delete", "duplicate", "truncate", "swap", "char",
                                   "number", "insert"]))
        if not lines:
            lines.append(draw(st.text(max_size=30)))
        elif op == "delete":
            del lines[i]
        elif op == "duplicate":
            lines.insert(i, lines[i])
        elif op == "truncate":
            lines[i] = lines[i][:draw(st.integers(0, len(lines[i])))]
        elif op == "swap":
            j = draw(st.integers(0, len(lines) - 1))
            lines[i], lines[j] = lines[j], lines[i]
        elif op == "char" and lines[i]:
            k = draw(st.integers(0, len(lines[i]) - 1))
            lines[i] = lines[i][:k] + draw(st.characters()) + lines[i][k + 1:]
        elif op == "number":
            digits = [k for k, c in enumerate(lines[i]) if c.isdigit()]
            if digits:
                k = draw(st.sampled_from(digits))
                number = str(draw(st.integers(-(2 ** 40), 2 ** 40)))
                lines[i] = lines[i][:k] + number + lines[i][k + 1:]
        else:
            lines.insert(i, draw(st.text(max_size=40)))
    return "\n".join(lines) + "\n"


def grammar_text(tokens: list[str]) -> st.SearchStrategy[str]:
    """Random text made of a format's tokens, numbers and a little noise."""
    token = st.one_of(st.sampled_from(tokens), st.integers(-(2 ** 33), 2 ** 33).map(str),
                      st.text(max_size=4))
    return st.lists(token, max_size=60).map(" ".join)


def _only_rigval_errors(action) -> None:
    try:
        action()
    except RigvalError as exc:
        assert "\n" not in str(exc)


@pytest.mark.parametrize("budget", BUDGETS)
def test_dbc_loader_raises_only_rigval_error(budget):
    @settings(max_examples=budget, **SETTINGS)
    @given(st.one_of(mutated(RIG_DBC_LINES), grammar_text(DBC_TOKENS)), st.booleans())
    def check(text, strict):
        _only_rigval_errors(lambda: load_dbc_text(text, "m.dbc", strict=strict))

    check()


@pytest.mark.parametrize("budget", BUDGETS)
def test_import_with_any_dbc_raises_only_rigval_error(budget):
    log = "\n".join(TRACES["log"]) + "\n"

    @settings(max_examples=budget // 2, **SETTINGS)
    @given(mutated(RIG_DBC_LINES), st.booleans(), st.booleans())
    def check(text, strict, decode):
        with tempfile.TemporaryDirectory() as tmp:
            (Path(tmp) / "t.log").write_text(log)
            (Path(tmp) / "m.dbc").write_text(text)
            _only_rigval_errors(lambda: import_file(
                Path(tmp) / "t.log", Path(tmp) / "o.mcap", [Path(tmp) / "m.dbc"],
                decode=decode, strict=strict))

    check()


@pytest.mark.parametrize("budget", BUDGETS)
@pytest.mark.parametrize("key, tokens", [("log", CANDUMP_TOKENS), ("asc", ASC_TOKENS)])
def test_import_of_any_log_lines_raises_only_rigval_error(budget, key, tokens):
    @settings(max_examples=budget // 2, **SETTINGS)
    @given(st.one_of(mutated(TRACES[key]), grammar_text(tokens)))
    def check(text):
        with tempfile.TemporaryDirectory() as tmp:
            path = Path(tmp) / f"t.{key}"
            path.write_text(text, errors="surrogatepass")
            out = Path(tmp) / "o.mcap"
            _only_rigval_errors(lambda: import_file(path, out))

    check()
