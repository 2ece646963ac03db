"""The logger: crash safety (SIGKILL), clean stop (SIGINT/SIGTERM), rotation without loss or
duplicates, a bus that goes away, udp_multicast between two processes, bad inputs."""

import os
import select
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import can
import numpy as np
import pytest

from rigval.acquisition.bus_receiver import BusReceiver
from rigval.acquisition.bus_tally import read_bus_stats
from rigval.acquisition.logger import LoggingSession, SessionOptions
from rigval.acquisition.raw_frames import RawFrames
from rigval.acquisition.recording_reader import read_metadata, read_raw, scan
from rigval.acquisition.rig_profile import BusConfig
from rigval.acquisition.traffic_sender import send
from tests.namespaces import run_in_network_namespace, run_on_small_disk

ROOT = Path(__file__).resolve().parents[2]
CHILD = Path(__file__).with_name("logger_child.py")
ENV = {**os.environ, "PYTHONPATH": str(ROOT)}


def sequence(frames) -> np.ndarray:
    """The sender's frame counter (bytes 0-3, little-endian)."""
    return frames.data[:, :4].copy().view("<u4").ravel().astype(np.int64)


def _wait_for_frames(path: Path, minimum: int, timeout_s: float = 30.0) -> None:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if path.exists() and path.stat().st_size > 0:
            try:
                if len(read_raw(path)) >= minimum:
                    return
            except Exception:  # noqa: BLE001 - the file is being written
                pass
        time.sleep(0.2)
    raise AssertionError(f"logger wrote fewer than {minimum} frames in {timeout_s} s")


def _start_child(tmp_path: Path, channel: str, rate: int, *extra: str, shell_prefix: str = "",
                 send_count: int | None = None):
    """The logger child in a session of its own (so a test can signal its process group);
    with `send_count`, its sender stops after that many frames and says so on stdout."""
    out = tmp_path / "run.mcap"
    args = [sys.executable, str(CHILD), channel, str(rate), "--out", str(out), "--quiet", *extra]
    if shell_prefix:
        args = ["bash", "-c", f'{shell_prefix}; exec "$@"', "child", *args]
    env = ENV if send_count is None else {**ENV, "SEND_COUNT": str(send_count)}
    proc = subprocess.Popen(args, env=env, stderr=subprocess.PIPE, text=True,
                            stdout=subprocess.PIPE if send_count else None,
                            start_new_session=True)
    return proc, out


def _wait_complete(path: Path, timeout_s: float = 20.0) -> bool:
    deadline = time.monotonic() + timeout_s
    while time.monotonic() < deadline:
        if scan(path).complete:
            return True
        time.sleep(0.1)
    return False


@pytest.mark.slow
@pytest.mark.parametrize("victims", ["logger", "process group"])
def test_sigkill_loses_at_most_the_last_second(tmp_path, victims):
    """SIGKILL of the logging process: its recording process finishes the file with every
    block it had. SIGKILL of both (the process group): the file is truncated, and chunks
    closed every 0.5 s bound what is lost. Killed as the sender's last frame goes out, the
    file's frames run on without a gap and end at most 2000 (1 s at 2000 Hz) short of the
    6000 sent (the first few may go before the logger opened the bus)."""
    sent, rate = 6000, 2000
    proc, out = _start_child(tmp_path, f"kill-{victims[0]}", rate, send_count=sent)
    try:
        ready, _, _ = select.select([proc.stdout], [], [], 60)
        assert ready and proc.stdout.readline().split() == ["sent", str(sent)]
        if victims == "logger":
            proc.send_signal(signal.SIGKILL)
        else:
            os.killpg(proc.pid, signal.SIGKILL)
        proc.wait(10)
    finally:
        proc.kill()
    if victims == "logger":
        assert _wait_complete(out), "the recording process did not finish the file"
    else:
        time.sleep(0.5)
        assert not scan(out).complete
    seq = sequence(read_raw(out))
    assert np.array_equal(np.diff(seq), np.ones(len(seq) - 1, np.int64))
    lost = sent - 1 - int(seq[-1])
    assert 0 <= lost <= rate, f"lost the last {lost} of {sent} frames"


@pytest.mark.slow
@pytest.mark.parametrize("signum", [signal.SIGINT, signal.SIGTERM])
def test_sigint_and_sigterm_close_the_file_cleanly(tmp_path, signum):
    """SIGINT as a terminal's Ctrl-C sends it (to the whole process group, the recording
    process included), SIGTERM as `kill PID` does (the logging process only)."""
    proc, out = _start_child(tmp_path, f"stop-{signum}", 2000, "--meta", "cycle=UDDS")
    try:
        _wait_for_frames(out, 1000)
        if signum == signal.SIGINT:
            os.killpg(proc.pid, signum)
        else:
            proc.send_signal(signum)
        _, err = proc.communicate(timeout=20)
    finally:
        proc.kill()
    assert proc.returncode == 0, err
    index = scan(out)
    assert index.complete and index.truncated_at is None
    frames = read_raw(out)
    seq = sequence(frames)
    assert np.array_equal(np.diff(seq), np.ones(len(seq) - 1, np.int64))
    stats = read_bus_stats(out)[f"stop-{signum}"]
    assert stats["source"] == "stats record" and stats["frames"] == len(frames)
    assert stats["lost_frames"] == 0
    assert read_metadata(out)["session"]["cycle"] == "UDDS"


def _virtual_session(tmp_path, channel, **options):
    config = BusConfig(name="rig", interface="virtual", channel=channel)
    return LoggingSession([config], SessionOptions(out=tmp_path / "out", **options),
                          status=False)


def _sender_thread(channel: str, count: int, rate: int) -> threading.Thread:
    def run():
        with can.Bus(interface="virtual", channel=channel) as bus:
            send(bus, count, rate)

    thread = threading.Thread(target=run, daemon=True)
    return thread


@pytest.mark.parametrize("writer", ["recording process", "in process"])
@pytest.mark.parametrize("rotation", [{"rotate_s": 0.4}, {"rotate_bytes": 20_000}])
def test_rotation_loses_and_duplicates_nothing(tmp_path, rotation, writer):
    session = _virtual_session(tmp_path, f"rot-{list(rotation)[0]}-{writer}",
                               duration_s=2.5, recording_process=writer != "in process",
                               **rotation)
    sender = _sender_thread(session.buses[0].channel, 4000, 2500)
    sender.start()
    session.run()
    sender.join(5)
    files = session.files
    assert len(files) >= 3
    assert files == sorted(files) == sorted((tmp_path / "out").iterdir())
    seq = np.concatenate([sequence(read_raw(f)) for f in files])
    assert np.array_equal(seq, np.arange(4000))
    for k, f in enumerate(files, start=1):
        index = scan(f)
        assert index.complete
        assert read_metadata(f)["session"]["segment"] == str(k)
    # the per-bus frame sequence continues across files
    firsts = [int(read_bus_stats(f)["rig"]["frames"]) for f in files]
    assert sum(firsts) == 4000


class _FlakyBus(can.BusABC):
    """Delivers `good` frames, then fails like an unplugged adapter."""

    def __init__(self, good: int):
        super().__init__(channel="flaky")
        self.left = good

    def _recv_internal(self, timeout):
        if self.left == 0:
            raise can.CanOperationError("adapter unplugged")
        self.left -= 1
        return can.Message(arbitration_id=1, data=b"\x01", timestamp=time.time()), False

    def send(self, msg, timeout=None):
        raise NotImplementedError


def test_bus_that_goes_away_is_reopened_and_the_session_goes_on():
    config = BusConfig(name="rig", interface="virtual", channel="reconnect-test")
    logged: list[str] = []
    receiver = BusReceiver(config, log=logged.append, bus=_FlakyBus(good=5))
    receiver.start()
    deadline = time.monotonic() + 10
    while receiver.reconnects == 0 and time.monotonic() < deadline:
        time.sleep(0.05)
    assert receiver.reconnects == 1 and receiver.connected
    with can.Bus(interface="virtual", channel="reconnect-test") as bus:
        for i in range(3):
            bus.send(can.Message(arbitration_id=2, data=bytes([i])))
        deadline = time.monotonic() + 5
        while receiver.received < 8 and time.monotonic() < deadline:
            time.sleep(0.05)
    receiver.stop()
    msgs, _, lost = receiver.drain()
    assert [m.arbitration_id for m in msgs] == [1] * 5 + [2] * 3 and lost == 0
    assert any("adapter unplugged" in line for line in logged)
    assert any("reconnected" in line for line in logged)


@pytest.mark.slow
def test_udp_multicast_between_two_processes(tmp_path):
    out = tmp_path / "udp.mcap"
    py = sys.executable
    script = (
        "set -e; "
        f"{py} -m rigval.cli.main log --interface udp_multicast --channel 239.74.163.2 "
        f"--bus-name udp --out {out} --duration 6 --quiet & L=$!; "
        f"{py} -m rigval.acquisition.traffic_sender --interface udp_multicast "
        "--channel 239.74.163.2 --count 10000 --rate 5000 --start-delay 2; wait $L")
    proc = run_in_network_namespace(script, env=ENV, cwd=ROOT)
    assert proc.returncode == 0, proc.stderr
    frames = read_raw(out)
    assert np.array_equal(sequence(frames), np.arange(10000))
    assert read_bus_stats(out)["udp"]["lost_frames"] == 0


@pytest.mark.slow
def test_two_udp_multicast_buses_each_record_only_their_own_group(tmp_path):
    """Both buses bind the same port; Linux would hand each socket both groups' datagrams
    (IP_MULTICAST_ALL): each bus must hold exactly what was sent on its group."""
    out = tmp_path / "two.mcap"
    py = sys.executable
    send = (f"{py} -m rigval.acquisition.traffic_sender --interface udp_multicast "
            "--rate 4000 --start-delay 2")
    script = (
        "set -e; "
        f"{py} -m rigval.cli.main log --interface udp_multicast --channel 239.74.163.21 "
        f"--channel 239.74.163.22 --bus-name pt --bus-name dyno --out {out} --duration 7 "
        "--quiet & L=$!; "
        f"{send} --channel 239.74.163.21 --count 8000 & S=$!; "
        f"{send} --channel 239.74.163.22 --count 6000; wait $S; wait $L")
    proc = run_in_network_namespace(script, env=ENV, cwd=ROOT)
    assert proc.returncode == 0, proc.stderr
    frames = read_raw(out)
    for bus, count in (("pt", 8000), ("dyno", 6000)):
        mine = sequence(frames)[frames.bus == frames.bus_names.index(bus)]
        assert np.array_equal(mine, np.arange(count)), bus
        assert read_bus_stats(out)[bus]["frames"] == count


class _SocketBus:
    """A bus that is only its socket (what the receive-side socket tuning looks at)."""

    def __init__(self, sock):
        self.sock = sock

    def fileno(self):
        return self.sock.fileno()


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="IP_MULTICAST_ALL is Linux's")
@pytest.mark.parametrize("family", ["AF_INET", "AF_INET6"])
def test_udp_multicast_socket_is_restricted_to_its_own_groups(family):
    """IP_MULTICAST_ALL (IPv6: IPV6_MULTICAST_ALL) goes from the kernel's default 1 to 0 on
    the bus's socket."""
    import socket

    from rigval.acquisition.bus_receiver import (
        IP_MULTICAST_ALL,
        IPV6_MULTICAST_ALL,
        receive_own_group_only,
    )

    level, option = ((socket.IPPROTO_IP, IP_MULTICAST_ALL) if family == "AF_INET"
                     else (socket.IPPROTO_IPV6, IPV6_MULTICAST_ALL))
    try:
        sock = socket.socket(getattr(socket, family), socket.SOCK_DGRAM)
    except OSError as exc:
        pytest.skip(f"no {family} sockets here: {exc}")
    with sock:
        assert sock.getsockopt(level, option) == 1
        assert receive_own_group_only(_SocketBus(sock))
        assert sock.getsockopt(level, option) == 0
    with can.Bus(interface="virtual", channel="no-socket") as bus:
        assert not receive_own_group_only(bus)


def _rigval(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "rigval.cli.main", *args], capture_output=True,
                          text=True, env=ENV, timeout=60)


def _main(capsys, *args: str) -> tuple[int, str, str]:
    """Run `rigval ARGS` in this process (a subprocess costs seconds of imports)."""
    from rigval.cli.main import main

    code = main(list(args))
    captured = capsys.readouterr()
    return code, captured.out, captured.err


def _assert_one_line_error(result, text: str) -> None:
    code, err = (result.returncode, result.stderr) if hasattr(result, "returncode") else \
        (result[0], result[2])
    assert code == 2, err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in err, err
    assert text in lines[0], lines[0]


def test_bad_input_in_a_real_process_is_one_line_exit_2(tmp_path):
    _assert_one_line_error(
        _rigval("log", "--interface", "no_such_if", "--channel", "x", "--out",
                str(tmp_path / "x.mcap")), "unknown interface 'no_such_if'")


def test_bad_inputs_are_one_line_exit_2(tmp_path, capsys):
    bad_dbc = tmp_path / "bad.dbc"
    bad_dbc.write_text('VERSION ""\nBO_ 1 X: 8 A\n SG_ S 0|8@1+\n')
    base = ["log", "--interface", "virtual", "--channel", "bad-inputs", "--duration", "0.2",
            "--quiet"]
    out = ["--out", str(tmp_path / "x.mcap")]
    cases = [
        ([*base, "--dbc", str(tmp_path / "missing.dbc"), *out], "DBC file not found"),
        ([*base, "--dbc", str(bad_dbc), *out], "invalid DBC"),
        (["log", "--interface", "no_such_if", "--channel", "x", *out],
         "unknown interface 'no_such_if'"),
        ([*base, "--out", "/proc/rigval-test/x.mcap"], "output directory does not exist"),
        ([*base, "--out", "/proc/x.mcap"], "cannot write"),
        ([*base, "--out", "/dev/full"], "No space left on device"),
        ([*base, "--meta", "novalue", *out], "KEY=VALUE"),
        (["log", "--out", str(tmp_path)], "say which buses"),
        (["info", str(tmp_path / "none.mcap")], "recording not found"),
        (["recover", str(bad_dbc), "-o", str(tmp_path / "r.mcap")], "not an MCAP file"),
    ]
    profile = tmp_path / "rig.toml"
    profile.write_text('[[bus]]\nname = "a"\ninterface = "virtual"\nchannel = "c"\nspeed = 1\n')
    cases.append((["log", "--config", str(profile), *out], "unknown key 'speed'"))
    for args, text in cases:
        _assert_one_line_error(_main(capsys, *args), text)


def test_cli_log_info_recover_end_to_end(tmp_path, capsys):
    import json

    out = tmp_path / "rec"
    code, _, err = _main(capsys, "log", "--config",
                         str(ROOT / "acquisition/profiles/example-rig.toml"), "--out", str(out),
                         "--duration", "0.5", "--quiet", "--meta", "test=smoke")
    assert code == 0, err
    files = sorted(out.iterdir())
    assert len(files) == 1 and files[0].name.startswith("rigval-")
    code, text, err = _main(capsys, "info", str(files[0]), "--json")
    assert code == 0, err
    summary = json.loads(text)
    assert set(summary["buses"]) == {"powertrain", "dyno"}
    assert summary["metadata"]["session"]["test"] == "smoke"
    assert summary["metadata"]["session"]["rig"] == "rig-2-speed-dct"
    assert "/can/powertrain/PSU_Status" in summary["decoded_channels"]
    code, text, _ = _main(capsys, "info", str(files[0]))
    assert code == 0 and "closed cleanly" in text
    code, text, _ = _main(capsys, "recover", str(files[0]), "-o", str(tmp_path / "fixed.mcap"))
    assert code == 0 and "recovered 0 frames" in text


def _periodic_frames(n: int, period_ns: int, length: int, flags: int, bus: str) -> RawFrames:
    """`n` frames of `length` bytes every `period_ns`, from 2026-01-01 on."""
    ts = 1_767_225_600_000_000_000 + period_ns * np.arange(n, dtype=np.int64)
    return RawFrames.from_matrix(ts, np.full(n, 0x100, np.uint32), np.full(n, flags, np.uint8),
                     np.full(n, 15 if length > 8 else length, np.uint8),
                     np.full(n, length, np.uint8), np.zeros((n, length), np.uint8),
                     np.zeros(n, np.uint16), [bus])


@pytest.mark.parametrize("speed", [None, "200.0"])
def test_bus_load_comes_from_the_recordings_timeline(tmp_path, speed):
    """Hand calculation, 500 kbit/s nominal, 2 Mbit/s data: a classic 8-byte base frame is
    47 + 64 bits = 222 us, 1000 of them after the first in 1 s = 22.2 %; a 64-byte FD frame
    with BRS is 29 bits nominal + 512 + 21 + 4 + 8 bits data = 58 + 272.5 us, 500 in 1 s =
    16.525 %. Unknown bit rate, or traffic sent at x200: no load, and why."""
    from rigval.acquisition.raw_frames import FLAG_BRS, FLAG_FD
    from rigval.acquisition.recording_info import format_summary, summarize
    from rigval.acquisition.recording_writer import RecordingWriter

    rates = {"bitrate": "500000", "data_bitrate": "2000000"}
    buses = {"classic": (_periodic_frames(1001, 1_000_000, 8, 0, "classic"), rates),
             "fd": (_periodic_frames(501, 2_000_000, 64, FLAG_FD | FLAG_BRS, "fd"), rates),
             "unknown": (_periodic_frames(11, 100_000_000, 8, 0, "unknown"), {"bitrate": ""})}
    path = tmp_path / "load.mcap"
    with RecordingWriter(path) as writer:
        writer.add_session_metadata({"speed": speed} if speed else {"cycle": "udds"})
        for name, (frames, config) in buses.items():
            writer.add_bus(name, config=config)
            writer.write_bus_frames(name, frames)
    summary = summarize(path)["buses"]
    text = format_summary(summarize(path))
    assert summary["unknown"]["bus_load_pct"] is None
    assert "load n/a (bit rate unknown)" in text
    if speed:
        for name in ("classic", "fd"):
            assert summary[name]["bus_load_pct"] is None
            assert summary[name]["bus_load_unknown"] == "traffic sent at x200 real time"
        return
    assert summary["classic"]["bus_load_pct"] == pytest.approx(22.2, abs=1e-9)
    assert summary["fd"]["bus_load_pct"] == pytest.approx(16.525, abs=0.006)
    assert "load 22.20 %" in text


def test_block_sinks_see_every_written_block(tmp_path):
    """A live view hooks in as a block sink on the writer loop (never the receive thread)."""
    seen: list[int] = []
    config = BusConfig(name="rig", interface="virtual", channel="sink-test")
    session = LoggingSession([config], SessionOptions(out=tmp_path / "s.mcap", duration_s=1.0),
                             status=False, block_sinks=[lambda frames: seen.append(len(frames))])
    sender = _sender_thread("sink-test", 1000, 2000)
    sender.start()
    written = session.run()
    sender.join(5)
    assert written == sum(seen) == len(read_raw(tmp_path / "s.mcap")) > 0


def test_cli_rerun_live_view_to_a_file(tmp_path, capsys):
    rrd = tmp_path / "live.rrd"
    code, _, err = _main(capsys, "log", "--interface", "virtual", "--channel", "live-cli",
                         "--dbc", "rig", "--out", str(tmp_path / "l.mcap"), "--duration",
                         "0.3", "--quiet", "--rerun", str(rrd))
    assert code == 0, err
    assert rrd.stat().st_size > 0
    _assert_one_line_error(
        _main(capsys, "log", "--interface", "virtual", "--channel", "live-cli",
              "--out", str(tmp_path / "m.mcap"), "--duration", "0.3", "--rerun", str(rrd)),
        "--rerun needs a DBC")


class _DeviceClockBus(can.BusABC):
    """Frames stamped by an interface clock that is not epoch time (seconds since power-up)."""

    def __init__(self, count: int):
        super().__init__(channel="device-clock")
        self.sent = 0
        self.count = count

    def _recv_internal(self, timeout):
        if self.sent >= self.count:
            time.sleep(0.01)
            return None, False
        self.sent += 1
        return can.Message(arbitration_id=7, data=bytes([self.sent % 256]),
                           timestamp=100.0 + self.sent * 1e-3), False

    def send(self, msg, timeout=None):
        raise NotImplementedError


def test_non_epoch_interface_clock_goes_to_device_timestamp(tmp_path):
    config = BusConfig(name="dev", interface="virtual", channel="unused")
    receiver = BusReceiver(config, bus=_DeviceClockBus(500))
    before = time.time_ns()
    session = LoggingSession([config], SessionOptions(out=tmp_path / "d.mcap", duration_s=0.6),
                             receivers=[receiver], status=False)
    session.run()
    frames = read_raw(tmp_path / "d.mcap")
    assert len(frames) == 500
    assert int(frames.timestamp_ns.min()) >= before  # one epoch time base in the file
    expected = np.round((100.0 + np.arange(1, 501) * 1e-3) * 1e9).astype(np.int64)
    np.testing.assert_array_equal(frames.device_timestamp_ns, expected)


def _log_virtual(tmp_path: Path, name: str, messages: list[can.Message], **bus_kwargs) -> object:
    """Log `messages` sent on a fresh virtual channel through a receiver of `bus_kwargs`."""
    config = BusConfig(name="f", interface="virtual", channel=name)
    rx = can.Bus(interface="virtual", channel=name, **bus_kwargs)
    receiver = BusReceiver(config, bus=rx)
    with can.Bus(interface="virtual", channel=name) as tx:
        for msg in messages:
            tx.send(msg)
    session = LoggingSession([config], SessionOptions(out=tmp_path / f"{name}.mcap",
                                                      duration_s=0.5),
                             receivers=[receiver], status=False)
    session.run()
    return read_raw(tmp_path / f"{name}.mcap")


def test_acceptance_filters_drop_other_ids_and_keep_order(tmp_path):
    """The receive thread calls the interface's `_recv_internal`; the bus's software filters
    must still apply exactly as `bus.recv()` applies them."""
    ids = [0x100, 0x101, 0x200, 0x1FF, 0x100, 0x18DAF100]
    msgs = [can.Message(arbitration_id=i, data=[k], is_extended_id=i > 0x7FF)
            for k, i in enumerate(ids)]
    frames = _log_virtual(tmp_path, "filter-test", msgs,
                          can_filters=[{"can_id": 0x100, "can_mask": 0x7FE, "extended": False}])
    assert frames.arbitration_id.tolist() == [0x100, 0x101, 0x100]
    assert frames.data[:, 0].tolist() == [0, 1, 4]


class _RecvOverridingBus(can.BusABC):
    """An interface that implements `recv()` itself (not `_recv_internal`)."""

    def __init__(self, count: int):
        super().__init__(channel="own-recv")
        self.left = count

    def recv(self, timeout=None):
        if self.left == 0:
            time.sleep(0.01)
            return None
        self.left -= 1
        return can.Message(arbitration_id=0x42, data=[self.left], timestamp=time.time())

    def send(self, msg, timeout=None):
        raise NotImplementedError


def test_an_interface_with_its_own_recv_is_received_through_it(tmp_path):
    config = BusConfig(name="own", interface="virtual", channel="unused")
    session = LoggingSession([config], SessionOptions(out=tmp_path / "o.mcap", duration_s=0.4),
                             receivers=[BusReceiver(config, bus=_RecvOverridingBus(200))],
                             status=False)
    session.run()
    frames = read_raw(tmp_path / "o.mcap")
    assert frames.data[:, 0].tolist() == list(range(199, -1, -1))


def _assert_kept_after_write_error(result, text: str, path: Path) -> None:
    """One line, exit 2, and the file reads back with every frame up to the failure."""
    _assert_one_line_error(result, text)
    assert "Exception in thread" not in result.stderr
    frames = read_raw(path)
    assert len(frames) > 1000
    seq = sequence(frames)
    assert np.array_equal(seq, np.arange(seq.size))


@pytest.mark.slow
def test_a_write_error_mid_session_stops_with_one_line_and_keeps_the_file(tmp_path):
    """The file system refuses more bytes part-way (RLIMIT_FSIZE: EFBIG) in the recording
    process: one line, exit 2, and what it wrote reads back."""
    proc, out = _start_child(tmp_path, "fsize-test", 5000, "--chunk-s", "0.2",
                             shell_prefix="ulimit -f 64")  # 64 blocks of 512 bytes
    try:
        _, err = proc.communicate(timeout=60)
    finally:
        proc.kill()
    _assert_kept_after_write_error(subprocess.CompletedProcess([], proc.returncode, "", err),
                                   "File too large", out)


@pytest.mark.slow
def test_a_full_disk_mid_session_stops_with_one_line_and_keeps_the_file(tmp_path):
    """`rigval log` (virtual interface) onto a 128 KiB tmpfs: ENOSPC stops the session
    like EFBIG does, and the file copied off the full disk reads back."""
    disk, kept = tmp_path / "disk", tmp_path / "kept"
    command = (f"{sys.executable} {CHILD} enospc-test 5000 --out {disk / 'run.mcap'} "
               "--quiet --chunk-s 0.2")
    result = run_on_small_disk(command, disk, "128k", kept, env=ENV, cwd=ROOT)
    _assert_kept_after_write_error(
        result, f"write to {disk / 'run.mcap'} failed: No space left on device",
        kept / "run.mcap")


def test_receive_buffer_is_enlarged_on_socket_buses_and_skipped_elsewhere():
    import socket

    from rigval.acquisition.bus_receiver import enlarge_receive_buffer

    with socket.socket(socket.AF_INET, socket.SOCK_DGRAM) as sock:
        assert enlarge_receive_buffer(_SocketBus(sock), 96 * 1024) == 96 * 1024
        assert sock.getsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF) == 2 * 96 * 1024
    with can.Bus(interface="virtual", channel="no-socket") as bus:
        assert enlarge_receive_buffer(bus) is None


def test_a_recording_process_that_dies_stops_the_session_with_one_line(tmp_path):
    """The child killed (say, by the OOM killer): the session stops with a RigvalError
    naming it, and the torn file keeps what was written."""
    from rigval.base.errors import RigvalError

    session = _virtual_session(tmp_path, "child-dies", duration_s=10.0)
    sender = _sender_thread("child-dies", 20_000, 2000)
    sender.start()

    def kill_child():
        time.sleep(1.5)
        session.recording._process.kill()

    threading.Thread(target=kill_child, daemon=True).start()
    with pytest.raises(RigvalError, match=r"recording process stopped \(exit code -9\)"):
        session.run()
    frames = read_raw(session.files[0])
    assert len(frames) > 0
    assert np.array_equal(sequence(frames), np.arange(len(frames)))
