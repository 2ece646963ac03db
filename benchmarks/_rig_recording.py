"""Shared set-up of the recording benchmarks: saturated synthetic rig traffic from rig.dbc,
written the way the logger writes it (0.1 s blocks per bus, chunks closed every 0.5 s)."""

from pathlib import Path

import numpy as np

from rigval.acquisition.dbc import load_dbc, rig_dbc_path
from rigval.acquisition.recording_writer import RecordingWriter
from rigval.acquisition.synthetic_traffic import rig_frames

# rig.dbc sends 430 frames/s per bus; x20 gives ~8,600 frames/s, a saturated 1 Mbit/s bus
SPEEDUP = 20.0


def rig_traffic(seconds: float, buses: int = 4, seed: int = 0):
    db = load_dbc(rig_dbc_path())
    names = tuple(f"can{i}" for i in range(buses))
    return rig_frames(db, seconds, bus_names=names, seed=seed, speedup=SPEEDUP)


def write_like_logger(path: Path, frames, decode: bool, block_s: float = 0.1,
                      chunk_s: float = 0.5) -> None:
    text = rig_dbc_path().read_text()
    ts = frames.timestamp_ns
    step = int(block_s * 1e9)
    per_chunk = max(1, round(chunk_s / block_s))
    with RecordingWriter(path, chunk_s=1e9) as w:
        for bus in frames.bus_names:
            w.add_bus(bus, dbcs=[("rig.dbc", text)] if decode else (), decode=decode)
        edges = np.arange(int(ts[0]), int(ts[-1]) + step, step)
        bounds = np.searchsorted(ts, edges)
        for k in range(len(edges) - 1):
            rows = np.arange(bounds[k], bounds[k + 1])
            for index, bus in enumerate(frames.bus_names):
                sel = rows[frames.bus[rows] == index]
                if sel.size:
                    w.write_bus_frames(bus, frames.take(sel))
            if (k + 1) % per_chunk == 0:
                w.close_chunk()
