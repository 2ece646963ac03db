"""raw_read: raw frames loaded into numpy arrays per second (goal >= 5 million).

A logger-style recording (4 buses x ~8,600 frames/s x 30 s, with the decoded layer, which
the raw read skips) read with `rigval.acquisition.read_raw`; best of 5.
"""

import tempfile
import time
from pathlib import Path

from _rig_recording import rig_traffic, write_like_logger

from rigval.acquisition.recording_reader import read_raw

GOAL_FRAMES_PER_S = 5e6


def run() -> dict:
    frames = rig_traffic(30.0)
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "rig.mcap"
        write_like_logger(path, frames, decode=True)
        best = float("inf")
        for _ in range(5):
            start = time.perf_counter()
            back = read_raw(path)
            best = min(best, time.perf_counter() - start)
        assert len(back) == len(frames)
        rate = len(frames) / best
        return {
            "frames": len(frames),
            "seconds": round(best, 4),
            "frames_per_s": round(rate),
            "goal": f">= {GOAL_FRAMES_PER_S:.0f} frames/s",
            "meets_goal": rate >= GOAL_FRAMES_PER_S,
        }
