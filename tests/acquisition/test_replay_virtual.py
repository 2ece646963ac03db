"""Replay onto the in-process virtual bus, captured by the logger: every frame arrives
unchanged, the spacing is kept (timing-error statistics), --loop, --bus and bad input."""

import threading
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from rigval.acquisition.interchange.messages import to_messages
from rigval.acquisition.raw_frames import RawFrames
from rigval.acquisition.recording_reader import read_raw
from rigval.acquisition.recording_writer import write_recording
from rigval.acquisition.replay import ReplaySource, send_frames
from rigval.acquisition.virtual_rig.live import log_virtual
from rigval.cli.main import main
from tests.acquisition.format_suite import assert_frames_equal, random_frames

FIXTURE = Path(__file__).resolve().parents[2] / "recordings" / "nedc-economic.mcap"


def _window(frames: RawFrames, seconds: float) -> RawFrames:
    return frames.take(frames.timestamp_ns < frames.timestamp_ns[0] + int(seconds * 1e9))


@pytest.fixture(scope="module")
def replayed(tmp_path_factory):
    """6 s of the NEDC fixture replayed in real time and logged."""
    original = _window(read_raw(FIXTURE), 6.0)
    out = tmp_path_factory.mktemp("replay") / "replayed.mcap"
    files, stats, received = log_virtual(
        lambda bus: send_frames(bus, original, speed=1.0), out, "test-replay-log",
        decode=False)
    return original, read_raw(files[0]), stats, received


def test_replay_to_log_round_trip_keeps_every_frame(tmp_path):
    """One minute of the NEDC fixture (error and FD frames included) at x20: every frame
    arrives, in order, unchanged."""
    original = _window(read_raw(FIXTURE), 60.0)
    files, stats, received = log_virtual(
        lambda bus: send_frames(bus, original, speed=20.0), tmp_path / "replayed.mcap",
        "test-replay-round-trip", decode=False)
    logged = read_raw(files[0])
    assert stats.sent == received == len(original) == len(logged)
    assert int(np.count_nonzero(original.is_error)) > 0 and int(original.is_fd.sum()) > 0
    # the logger stamps frames at reception: compare everything but the timestamps (the DLC
    # codes of FD frames too: python-can carries their data length as dlc, the logger
    # stores the code again)
    assert_frames_equal(replace(logged, timestamp_ns=original.timestamp_ns), original)


def test_replay_keeps_the_spacing(replayed):
    """Timing error of the captured frames against the original spacing / speed."""
    original, logged, _, _ = replayed
    want = (original.timestamp_ns - original.timestamp_ns[0]).astype(np.float64)
    got = (logged.timestamp_ns - logged.timestamp_ns[0]).astype(np.float64)
    error = got - want
    error -= np.median(error)  # the capture's start is arbitrary
    cycle_ns = 10e6  # the fastest messages' period (loose bounds: a loaded 2-core machine)
    assert np.median(np.abs(error)) < 0.25 * cycle_ns
    # the tail depends on what else the 2 cores run (xdist runs a heavy test beside this one:
    # 12 ms p90 seen then; under 10 ms alone); it bounds gross mis-spacing, not scheduler jitter
    assert np.percentile(np.abs(error), 90) < 3.0 * cycle_ns
    # no drift: the last second is as much on time as the whole replay
    assert abs(np.median(error[want > want[-1] - 0.5e9])) < 0.5 * cycle_ns


def test_loop_starts_over_until_stopped():
    import can

    frames = _window(read_raw(FIXTURE), 0.1)
    stop = threading.Event()
    tx = can.Bus(interface="virtual", channel="test-loop")
    rx = can.Bus(interface="virtual", channel="test-loop")
    timer = threading.Timer(0.45, stop.set)
    timer.start()
    try:
        stats = send_frames(tx, frames, speed=1.0, loop=True, stop=stop)
    finally:
        timer.cancel()
        tx.shutdown()
    got = 0
    while rx.recv(0) is not None:
        got += 1
    rx.shutdown()
    assert stats.passes >= 3 and got == stats.sent > 3 * len(frames)


def test_bus_selects_one_bus(rig_recording):
    frames = RawFrames.concat(list(ReplaySource(rig_recording, "dyno")))
    assert frames.bus_names == ["dyno"] and len(frames) > 0


@pytest.mark.parametrize("make, message", [
    (lambda p: p.write_bytes(b"not an mcap file at all"), "not an MCAP file"),
    (lambda p: None, "not found"),
])
def test_replay_cli_bad_input(tmp_path, capsys, make, message):
    path = tmp_path / "bad.mcap"
    make(path)
    assert main(["replay", str(path), "--interface", "virtual", "--channel", "x"]) == 2
    err = capsys.readouterr().err.strip()
    assert message in err and "\n" not in err


def test_replay_cli_unknown_bus(capsys):
    assert main(["replay", str(FIXTURE), "--interface", "virtual", "--channel", "x",
                 "--bus", "nope"]) == 2
    assert "no bus 'nope'" in capsys.readouterr().err


def test_replay_selections_keep_hardware_timestamps(tmp_path, monkeypatch):
    """Leaving error frames out and building Messages a block at a time keep the frames'
    hardware timestamps (a sent Message carries one time: the recording's)."""
    import can

    from rigval.acquisition import replay

    frames = random_frames(5000, seed=22, buses=("can0", "can1"), device=True)
    path = tmp_path / "dev.mcap"
    write_recording(path, frames, decode=False)
    loaded = RawFrames.concat(list(ReplaySource(path, error_frames=False)))
    kept = frames.take(~frames.is_error)
    assert 0 < len(kept) < len(frames)
    assert_frames_equal(loaded, kept, check_device_timestamps=True)
    blocks = []

    def spy(block):
        blocks.append(block)
        return to_messages(block)

    monkeypatch.setattr(replay, "to_messages", spy)
    bus = can.Bus(interface="virtual", channel="test-replay-hardware-time")
    try:
        stats = send_frames(bus, loaded, speed=1e6)
    finally:
        bus.shutdown()
    assert stats.sent == len(kept) and len(blocks) == -(-len(kept) // replay.BLOCK_FRAMES)
    assert_frames_equal(RawFrames.concat(blocks), kept, check_device_timestamps=True)
