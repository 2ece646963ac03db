"""Property: whatever text a cycle CSV holds, the loader returns a valid cycle or raises a
one-line RigvalError naming the file; no other exception escapes."""

import numpy as np
import pytest
from hypothesis import event, given, settings
from hypothesis import strategies as st

from rigval.base.errors import RigvalError
from rigval.sims.cycles import Cycle, read_cycle_csv

COLUMNS = ("time_s", "speed_mph", "speed_kmh", "speed_mps", "grade_pct", "phase", "t", "")
CELLS = st.one_of(
    st.integers(-5, 2000).map(str),
    st.floats(allow_nan=True, allow_infinity=True).map(repr),
    st.sampled_from(["", " ", "nan", "-inf", "1e400", "abc", '"', '"1,2"', "1_0", "0x1", "\x00"]),
    st.text(max_size=4),
)
ROW = st.lists(CELLS, min_size=0, max_size=5)
STRUCTURED = st.builds(
    lambda header, rows, newline: newline.join(
        [",".join(header)] + [",".join(r) for r in rows]) + newline,
    st.lists(st.sampled_from(COLUMNS), min_size=1, max_size=5),
    st.lists(ROW, max_size=12),
    st.sampled_from(["\n", "\r\n", "\r"]),
)
VALID = st.builds(  # mostly loadable: increasing times, non-negative speeds, now and then a flaw
    lambda col, steps, speeds: f"time_s,{col}\n" + "".join(
        f"{t},{v!r}\n" for t, v in zip(np.cumsum(steps).tolist(), speeds, strict=False)),
    st.sampled_from(["speed_mph", "speed_kmh", "speed_mps"]),
    st.lists(st.integers(-1, 30), min_size=2, max_size=20),
    st.lists(st.floats(-1.0, 300.0), min_size=2, max_size=20),
)
# arbitrary text, encoded so that lone surrogates become undecodable bytes
CSV_BYTES = st.one_of(VALID, STRUCTURED, st.text()).map(
    lambda s: s.encode("utf-8", "surrogatepass"))


def _check(tmp_path_factory, data: bytes) -> None:
    path = tmp_path_factory.getbasetemp() / "prop.csv"
    path.write_bytes(data)
    try:
        cycle = read_cycle_csv(path)
    except RigvalError as exc:
        message = str(exc)
        assert str(path) in message and "\n" not in message and "\r" not in message
        event("RigvalError")
        return
    event("loaded")
    assert isinstance(cycle, Cycle) and len(cycle.time_s) >= 2
    assert cycle.time_s.shape == cycle.speed_mps.shape
    assert np.isfinite(cycle.time_s).all() and (np.diff(cycle.time_s) > 0).all()
    assert np.isfinite(cycle.speed_mps).all() and (cycle.speed_mps >= 0).all()
    if cycle.grade_pct is not None:
        assert np.isfinite(cycle.grade_pct).all()


@settings(max_examples=100, deadline=None)
@given(data=CSV_BYTES)
def test_only_rigval_errors_escape_the_cycle_loader(tmp_path_factory, data):
    _check(tmp_path_factory, data)


@pytest.mark.fuzz
@settings(max_examples=2000, deadline=None)
@given(data=CSV_BYTES)
def test_only_rigval_errors_escape_the_cycle_loader_many_examples(tmp_path_factory, data):
    _check(tmp_path_factory, data)
