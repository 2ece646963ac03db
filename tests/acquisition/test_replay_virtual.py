"""Replay onto the in-process virtual bus, captured by the logger: every frame arrives
unchanged, the spacing is kept (timing-error statistics), --loop, --bus and bad input."""

import gc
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
from rigval.acquisition.virtual_rig.live import LIVE_GC_THRESHOLD, log_virtual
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


def test_a_live_run_collects_garbage_less_often_and_restores_it(tmp_path):
    """While frames stream (a tracked python-can Message each) the young generation is
    collected every LIVE_GC_THRESHOLD allocations; the threshold is restored after, also
    when the sender fails, and then the logger has stopped (no thread left running)."""
    before = gc.get_threshold()
    seen = []

    def send(bus, fail=False):
        seen.append(gc.get_threshold())
        if fail:
            raise OSError("sender failed")
        return send_frames(bus, _window(read_raw(FIXTURE), 1.0), speed=100.0)

    files, stats, received = log_virtual(send, tmp_path / "a.mcap", "test-gc-live", decode=False)
    assert stats.sent == received > 0
    with pytest.raises(OSError, match="sender failed"):
        log_virtual(lambda bus: send(bus, fail=True), tmp_path / "b.mcap", "test-gc-fail",
                    decode=False)
    assert not [t.name for t in threading.enumerate() if t.name in ("demo-logger", "rx-rig")]
    assert seen == [(LIVE_GC_THRESHOLD, *before[1:])] * 2 and before[0] < LIVE_GC_THRESHOLD
    assert gc.get_threshold() == before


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


def test_every_virtual_recipient_gets_each_frame_once_uncopied():
    """The virtual bus hands each recipient the sent Message itself (no per-frame deep
    copy); both recipients read every frame, bit for bit."""
    import copy

    import can

    from rigval.acquisition.can_messages import frames_from_messages
    from rigval.acquisition.replay import SentOnce

    frames = _window(read_raw(FIXTURE), 0.5)
    tx = can.Bus(interface="virtual", channel="test-sent-once", preserve_timestamps=True)
    rxs = [can.Bus(interface="virtual", channel="test-sent-once") for _ in range(2)]
    try:
        stats = send_frames(tx, frames, speed=1e6)
        got = [list(iter(lambda bus=rx: bus.recv(0), None)) for rx in rxs]
    finally:
        for bus in (tx, *rxs):
            bus.shutdown()
    assert stats.sent == len(frames) == len(got[0]) == len(got[1]) > 100
    assert all(a is b and copy.deepcopy(a) is a for a, b in zip(*got, strict=True))
    assert isinstance(got[0][0], SentOnce) and got[0][0].is_rx
    received = frames_from_messages(got[0], frames.bus_names[0])
    for column in ("arbitration_id", "flags", "length", "data"):
        np.testing.assert_array_equal(getattr(received, column), getattr(frames, column))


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

    def spy(block, *args):
        blocks.append(block)
        return to_messages(block, *args)

    monkeypatch.setattr(replay, "to_messages", spy)
    bus = can.Bus(interface="virtual", channel="test-replay-hardware-time")
    try:
        stats = send_frames(bus, loaded, speed=1e6)
    finally:
        bus.shutdown()
    assert stats.sent == len(kept) and len(blocks) == -(-len(kept) // replay.BLOCK_FRAMES)
    assert_frames_equal(RawFrames.concat(blocks), kept, check_device_timestamps=True)


SESSION = FIXTURE.parent / "ece3-pt-dyno"  # a rotated session: several segments, two buses


def _session_frames(paths) -> RawFrames:
    """What a replay of `paths` must send: every segment read whole, in time order (stable:
    a tie keeps file order)."""
    from rigval.acquisition.session_files import open_session

    frames = RawFrames.concat([read_raw(p) for p in open_session(paths).paths])
    return frames.take(np.argsort(frames.timestamp_ns, kind="stable"))


class _Capture:
    """A bus that keeps what is sent, and calls `on_send` before each message."""

    def __init__(self, on_send=None):
        self.messages = []
        self.on_send = on_send

    def send(self, msg, timeout=None):
        if self.on_send is not None:
            self.on_send(self)
        self.messages.append(msg)


def _received(messages, bus_names=None) -> RawFrames:
    """The Messages as RawFrames; with `bus_names`, channel = bus index (as replay sends
    them: the virtual interface replaces the channel)."""
    from rigval.acquisition.can_messages import frames_from_messages

    frames = frames_from_messages(messages)
    if bus_names is None:
        return frames
    return replace(frames, bus=np.array([m.channel for m in messages], np.uint16),
                   bus_names=list(bus_names))


def test_cli_replays_a_rotated_session_on_virtual_in_time_order(capsys):
    """`rigval replay DIR/` sends every frame of every segment of both buses, in timestamp
    order, unchanged (the virtual bus stamps frames as it receives them)."""
    import can

    want = _session_frames([SESSION])
    assert len(set(want.bus.tolist())) == 2
    rx = can.Bus(interface="virtual", channel="test-replay-session")
    try:
        assert main(["replay", str(SESSION), "--interface", "virtual", "--channel",
                     "test-replay-session", "--speed", "1e6", "--quiet"]) == 0
        messages = []
        while (msg := rx.recv(0)) is not None:
            messages.append(msg)
    finally:
        rx.shutdown()
    assert f"{len(want)} frames sent (1 pass(es))" in capsys.readouterr().err
    got = _received(messages)
    assert_frames_equal(replace(got, timestamp_ns=want.timestamp_ns), want, check_buses=False)


def test_session_replay_keeps_timestamps_and_buses():
    """Sent Messages keep the recording's timestamps (the float seconds python-can carries)
    and bus (as the channel index), frame for frame in time order."""
    want = _session_frames([SESSION])
    rx = _Capture()
    stats = send_frames(rx, ReplaySource([SESSION]), speed=1e6)
    got = _received(rx.messages, want.bus_names)
    assert stats.sent == len(want) and stats.passes == 1
    assert bool(np.all(np.diff(got.timestamp_ns) >= 0))
    assert_frames_equal(got, want, timestamp_tolerance_ns=1_000)


@pytest.mark.parametrize("layout", ["interleaved", "bus after bus"])
def test_overlapping_blocks_of_two_buses_go_out_in_time_order(tmp_path, layout):
    """Blocks of two buses whose time ranges overlap (the logger's layout), or one bus
    written whole before the other, a chunk per block: the frames still go out in
    timestamp order, each frame once, hardware timestamps kept, a chunk or so held."""
    from rigval.acquisition.recording_writer import RecordingWriter

    frames = random_frames(6000, seed=31, buses=("pt", "dyno"), device=True)
    path = tmp_path / "overlap.mcap"
    per_bus = [np.array_split(np.flatnonzero(frames.bus == i), 7) for i in range(2)]
    order = ([(b, k) for k in range(7) for b in (0, 1)] if layout == "interleaved"
             else [(b, k) for b in (0, 1) for k in range(7)])
    with RecordingWriter(path) as w:
        for name in frames.bus_names:
            w.add_bus(name, decode=False)
        for b, k in order:
            w.write_bus_frames(frames.bus_names[b], frames.take(per_bus[b][k]))
            w.close_chunk()
    rx = _Capture()
    parts = list(ReplaySource(path))
    stats = send_frames(rx, parts, speed=1e9)
    got = _received(rx.messages, frames.bus_names)
    assert stats.sent == len(frames)
    assert bool(np.all(np.diff(got.timestamp_ns) >= 0))
    assert_frames_equal(got, frames, timestamp_tolerance_ns=1_000)
    assert_frames_equal(RawFrames.concat(parts), frames, check_device_timestamps=True)
    assert len(parts) > 7  # read by chunk start time: a chunk or so held, not the file


def _count_chunks(monkeypatch) -> list[int]:
    """Count the chunks the session reader reads (one entry per chunk: its frames)."""
    from rigval.acquisition import session_files

    read: list[int] = []
    original = session_files.reader.read_chunk_frames

    def spy(*args, **kwargs):
        frames, block_starts_ns = original(*args, **kwargs)
        read.append(len(frames))
        return frames, block_starts_ns

    monkeypatch.setattr(session_files.reader, "read_chunk_frames", spy)
    return read


def test_replay_reads_the_session_as_it_sends(monkeypatch):
    """The first frame goes out after the first chunk was read (the session is read a
    chunk at a time, in time order), not the whole session."""
    read = _count_chunks(monkeypatch)
    source = ReplaySource([SESSION])
    chunks = sum(len(s.index.chunks) for s in source.session.segments)
    at_first_send = []
    rx = _Capture(lambda bus: at_first_send.append(len(read)) if not bus.messages else None)
    stats = send_frames(rx, source, speed=1e9)
    assert stats.sent == sum(read) and at_first_send == [at_first_send[0]]
    assert len(read) == chunks and 1 <= at_first_send[0] <= 2 < chunks  # not every chunk


def test_loop_reads_the_session_again_for_each_pass(monkeypatch):
    """--loop: the second pass re-reads the session from its first chunk and sends the
    same frames again."""
    read = _count_chunks(monkeypatch)
    source = ReplaySource([SESSION], bus="dyno")
    want = RawFrames.concat(list(source))
    chunks_per_pass = len(read)
    read.clear()
    stop = threading.Event()

    def stop_after_two_passes(bus):
        if len(bus.messages) == 2 * len(want) - 1:
            stop.set()

    rx = _Capture(stop_after_two_passes)
    stats = send_frames(rx, source, speed=1e9, loop=True, stop=stop)
    assert stats.passes == 2 and stats.sent == 2 * len(want) and len(read) == 2 * chunks_per_pass
    first, second = (_received(rx.messages[k * len(want):(k + 1) * len(want)], ["dyno"])
                     for k in range(2))
    assert_frames_equal(first, want, timestamp_tolerance_ns=1_000)
    assert_frames_equal(second, want, timestamp_tolerance_ns=1_000)


def test_loop_needs_parts_it_can_read_again():
    frames = random_frames(10, seed=3)
    with pytest.raises(ValueError, match="iterate again"):
        send_frames(_Capture(), iter([frames]), loop=True)


def test_replay_cli_missing_segment_is_one_line_unless_allowed(tmp_path, capsys):
    """A session with a missing segment: one line naming it, exit 2; --allow-gaps replays
    the rest."""
    import shutil

    files = sorted(SESSION.glob("*.mcap"))
    for f in files[:1] + files[2:]:
        shutil.copy(f, tmp_path / f.name)
    argv = ["replay", str(tmp_path), "--interface", "virtual", "--channel", "test-gap",
            "--speed", "1e9", "--quiet"]
    assert main(argv) == 2
    err = capsys.readouterr().err.strip()
    assert files[1].name in err and "\n" not in err
    assert main([*argv, "--allow-gaps"]) == 0
    want = sum(len(read_raw(f)) for f in files[:1] + files[2:])
    err = capsys.readouterr().err
    assert f"{want} frames sent" in err and f"segment file {files[1].name} is missing" in err
