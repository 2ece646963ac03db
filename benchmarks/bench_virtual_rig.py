"""Virtual rig: a whole NEDC of rig traffic (plant + ~508k frames, vectorised encoding) and
its direct recording, and how fast the live path moves frames over the in-process virtual
bus into the logger (unpaced: the sender never waits).

Goal ("generating the traffic for a whole cycle should be fast"): the whole NEDC's
traffic in < 5 s (JSON key `traffic_s`), i.e. >= 100x real time.
"""

import tempfile
import time
from pathlib import Path

GOAL_TRAFFIC_S = 5.0
LIVE_SECONDS = 60.0  # rig seconds sent over the virtual bus for the live figure


def run() -> dict:
    from rigval.acquisition.virtual_rig import RigConfig, build_run, record_direct
    from rigval.acquisition.virtual_rig.live import log_rig_run

    build_run("nedc", "economic", duration_s=1.0)  # numba compile / cache load, not timed
    t0 = time.perf_counter()
    run_ = build_run("nedc", "economic", None, RigConfig())
    frames = len(run_.traffic.frames)  # the traffic is generated when asked for
    traffic_s = time.perf_counter() - t0
    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.perf_counter()
        path = record_direct(Path(tmp) / "nedc.mcap", run_, decode=False)  # as the fixtures
        record_s = time.perf_counter() - t0
        size_mb = path.stat().st_size / 1e6
        live = build_run("nedc", "economic", None, RigConfig(), time.time_ns(), LIVE_SECONDS)
        t0 = time.perf_counter()
        _, sent, received = log_rig_run(live, Path(tmp) / "live.mcap", "bench-virtual-rig",
                                        1e6, decode=False)
        live_s = time.perf_counter() - t0
    return {
        "nedc_frames": frames,
        "traffic_s": round(traffic_s, 3),
        "traffic_frames_per_s": round(frames / traffic_s),
        "direct_record_s": round(record_s, 3),
        "fixture_size_mb": round(size_mb, 2),
        "live_virtual_bus_frames_per_s": round(received / live_s),
        "live_frames_lost": sent.sent - received,
        "goal": f"whole NEDC traffic < {GOAL_TRAFFIC_S} s",
        "meets_goal": traffic_s < GOAL_TRAFFIC_S,
    }
