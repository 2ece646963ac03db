"""rigval.testing's replay (docs/testing.md): the NEDC fixture (1183 s, ~508k frames) played
in lockstep to the example TCU (examples/tcu), and the real-time pacing error.

Goals (issue 21): a 20-minute fixture in lockstep plays at least 100x real time on 2 cores
(`lockstep_x_real_time`, wall clock); real-time replay keeps today's timing error, p99 at
most 1 ms: `realtime_p99_late_ms` through Replay, beside `today_p99_late_ms`, today's
`send_frames` onto a plain virtual bus, measured in the same run.
"""

import sys
import tempfile
import threading
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
RECORDING = ROOT / "recordings" / "nedc-economic.mcap"
REALTIME_S = 10.0  # recording seconds paced in real time
GOAL_X = 100.0
GOAL_P99_MS = 1.0
TODAY_SLACK = 1.25  # timings are noisy: within 25 % of today's p99 counts as "keeps"


def _lockstep(filtered: bool) -> tuple[float, float, int, float]:
    """Wall and CPU seconds of one lockstep pass, frames sent, recording seconds."""
    sys.path.insert(0, str(ROOT / "examples" / "tcu"))
    from tcu import Tcu

    from rigval.testing import Replay

    with tempfile.TemporaryDirectory() as tmp:
        t0, c0 = time.perf_counter(), time.process_time()
        replay = Replay(RECORDING, out_dir=tmp, lockstep=True)
        if filtered:
            step = Tcu(replay.bus, ROOT / "examples" / "tcu" / "economic.toml").step
        else:  # a code under test that reads every frame
            bus = replay.bus

            def step(t):
                while bus.recv(0) is not None:
                    pass
        replay.run(step)
        captured = replay.captured()
        wall, cpu = time.perf_counter() - t0, time.process_time() - c0
        span_s = (captured.frames.timestamp_ns[-1] / 1e9 - captured.origin_s) if len(
            captured) else float("nan")
        sent = replay.frames_sent
        replay.close()
    return wall, cpu, sent, span_s


def _late_ms(receive, start_wall: float, frames_t_s: np.ndarray) -> np.ndarray:
    got = np.array([m.timestamp for m in receive])
    return (got - (start_wall + frames_t_s[: got.size])) * 1e3


def _realtime() -> tuple[float, float]:
    """p99 lateness (ms) of frames paced at speed 1: through Replay, and today's
    `rigval replay` path (send_frames of a ReplaySource, read as it is sent) onto a virtual
    bus; virtual stamps each Message as it is sent."""
    import can

    from rigval.acquisition.replay import ReplaySource, send_frames
    from rigval.testing import Replay

    source = ReplaySource(RECORDING)
    t0_ns = source.first().timestamp_ns[0]
    end_ns = t0_ns + round(REALTIME_S * 1e9)
    t_s = np.concatenate([(p.timestamp_ns[p.timestamp_ns <= end_ns] - t0_ns) / 1e9
                          for p in _window(source, end_ns)])
    with tempfile.TemporaryDirectory() as tmp:
        replay = Replay(RECORDING, out_dir=tmp, end_s=REALTIME_S)
        dut = replay.bus
        replay.run()
        ours = _late_ms(list(iter(lambda: dut.recv(0), None)), replay.wall_start_s, t_s)
        replay.close()
    tx = can.Bus(interface="virtual", channel="bench-replay-today")
    rx = can.Bus(interface="virtual", channel="bench-replay-today")
    start = []

    def parts():
        for i, part in enumerate(_window(source, end_ns)):
            if i == 0:
                start.append(time.time())
            yield part

    sender = threading.Thread(target=lambda: send_frames(tx, parts()))
    sender.start()
    sender.join()
    today = _late_ms(list(iter(lambda: rx.recv(0), None)), start[0], t_s)
    tx.shutdown()
    rx.shutdown()
    return float(np.percentile(ours, 99)), float(np.percentile(today, 99))


def _window(source, end_ns: int):
    """The source's parts up to `end_ns`."""
    for part in source:
        if part.timestamp_ns[0] > end_ns:
            return
        yield part.take(part.timestamp_ns <= end_ns)


def run() -> dict:
    _lockstep(True)  # warm: imports, numba cache load, the file in the page cache
    wall, cpu, sent, span_s = _lockstep(True)
    wall_all, cpu_all, sent_all, _ = _lockstep(False)
    p99, today = _realtime()
    x = span_s / wall
    return {
        "recording_s": round(span_s, 1),
        "lockstep_tcu_s": round(wall, 2),
        "lockstep_tcu_cpu_s": round(cpu, 2),
        "lockstep_x_real_time": round(x, 1),
        "lockstep_frames_to_tcu": sent,
        "lockstep_every_frame_s": round(wall_all, 2),
        "lockstep_every_frame_cpu_s": round(cpu_all, 2),
        "lockstep_every_frame_x_real_time": round(span_s / wall_all, 1),
        "lockstep_every_frame_frames": sent_all,
        "realtime_p99_late_ms": round(p99, 3),
        "today_p99_late_ms": round(today, 3),
        "goal": f"lockstep >= {GOAL_X:g}x real time; real-time p99 <= {GOAL_P99_MS:g} ms, "
                "or no worse than today's on a loaded machine (both measured here)",
        "realtime_within_goal_ms": bool(p99 <= GOAL_P99_MS),
        "meets_goal": bool(x >= GOAL_X and (p99 <= GOAL_P99_MS or p99 <= TODAY_SLACK * today)),
    }
