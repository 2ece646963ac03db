"""RerunLiveSink: decoded signals tee'd to an .rrd, thinned, and dropped (not blocking) when full."""

import threading

import numpy as np
import pytest
from rerun.chunk import RrdReader

from rigval.acquisition.dbc import load_dbc, rig_dbc_path
from rigval.acquisition.live_view import RerunLiveSink
from rigval.acquisition.raw_frames import RawFrames
from rigval.acquisition.synthetic_traffic import rig_frames
from rigval.analysis.decode import canonical_series, decode_frames
from rigval.base.errors import RigvalError


def _blocks(frames: RawFrames, period_ns: int) -> list[RawFrames]:
    t = frames.timestamp_ns
    edges = np.searchsorted(t, np.arange(t[0], t[-1] + period_ns, period_ns))
    out = []
    for a, b in zip(edges[:-1], edges[1:], strict=True):
        out.append(frames.take(slice(a, b)))
    return out


def _scalars(path) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    out: dict[str, list] = {}
    for chunk in RrdReader(path).stream():
        d = chunk.to_record_batch().to_pydict()
        if "Scalars:scalars" in d:
            t = np.array([x.total_seconds() for x in d["time"]])
            y = np.array([v[0] for v in d["Scalars:scalars"]])
            out.setdefault(chunk.entity_path, []).append((t, y))
    return {
        k: (np.concatenate([p[0] for p in v]), np.concatenate([p[1] for p in v]))
        for k, v in out.items()
    }


@pytest.fixture(scope="module")
def db():
    return load_dbc(rig_dbc_path())


def test_tee_to_rrd_logs_thinned_decoded_signals(db, tmp_path):
    frames = rig_frames(db, 3.0)
    path = tmp_path / "live.rrd"
    with RerunLiveSink(db, rrd_path=path, max_rate_hz=20.0, flush_period_s=0.01) as sink:
        for block in _blocks(frames, 100_000_000):
            assert sink.push(block)
    assert sink.dropped_blocks == 0 and not sink.errors
    logged = _scalars(path)
    expected = canonical_series(decode_frames(frames, db), db)
    assert "/live/motor_speed_rpm" in logged and "/live/dc_voltage_v" in logged
    for name, (t_ref, y_ref) in expected.items():
        t, y = logged[f"/live/{name}"]
        assert np.all(np.diff(np.floor(t * 20.0)) > 0)  # one sample per 1/max_rate_hz slot
        assert t.size >= 0.8 * min(t_ref.size, 3.0 * 20)  # but not much less
        idx = np.searchsorted(t_ref, t - 1e-9)  # every logged sample is a decoded one
        np.testing.assert_allclose(t_ref[idx], t, atol=1e-6)
        np.testing.assert_array_equal(y_ref[idx], y)
    assert min(t.min() for t, _ in logged.values()) < 0.05  # seconds from the first frame


def test_full_queue_drops_instead_of_blocking(db, tmp_path):
    release = threading.Event()
    sink = RerunLiveSink(db, rrd_path=tmp_path / "x.rrd", max_queue_blocks=2, flush_period_s=0.0)
    original = sink._log_blocks
    sink._log_blocks = lambda blocks: (release.wait(10), original(blocks))
    blocks = _blocks(rig_frames(db, 1.0), 50_000_000)
    results = [sink.push(b) for b in blocks]  # returns at once although nothing is consumed
    assert not all(results) and sink.dropped_blocks == results.count(False) > 0
    release.set()
    sink.close()
    assert sink.pushed_blocks == results.count(True)


def test_needs_a_target(db, monkeypatch):
    with pytest.raises(ValueError, match="needs a target"):
        RerunLiveSink(db)
    monkeypatch.delenv("DISPLAY", raising=False)
    monkeypatch.delenv("WAYLAND_DISPLAY", raising=False)
    with pytest.raises(RigvalError, match="no display"):
        RerunLiveSink(db, spawn=True)
