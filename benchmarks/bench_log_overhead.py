"""log_overhead: frames/s of the rigval logger vs a bare `bus.recv()` loop vs python-can's
own logger writing BLF, all draining the same kind of bus side by side.

Each run pre-fills a python-can `virtual` bus with N rig frames (rig.dbc traffic, so the
logger also writes the decoded layer), then times how fast the consumer takes all N:
- bare: `bus.recv()` N times (and `bus._recv_internal()`, the call the logger makes);
- rigval: `LoggingSession` (receive thread, writer loop, recording process writing the MCAP
  raw + decoded layer) until all N are received, written and the file is closed;
- can_logger_blf: `can.Notifier` + `can.BLFWriter` (what `python -m can.logger -f x.blf`
  runs) until all N are received and the writer stopped.
Goals: rigval >= 0.9 x bare, and >= can_logger_blf (rigval with the decoded layer, the
default; `--no-decode` reported beside it). `rigval_rerun` is the default logger with the
live Rerun view teeing to an .rrd (`rigval log --rerun FILE.rrd`); `ratio_rerun_vs_plain`
says how much it slows reception. Median of 3 interleaved rounds.
"""

import statistics
import tempfile
import threading
import time
from pathlib import Path

import can
from _rig_recording import rig_traffic

from rigval.acquisition.bus_receiver import BusReceiver
from rigval.acquisition.can_messages import messages_from_frames
from rigval.acquisition.dbc import load_dbc, rig_dbc_path
from rigval.acquisition.logger import LoggingSession, SessionOptions
from rigval.acquisition.rig_profile import BusConfig

N_FRAMES = 1_000_000  # ~4 s per run: the rate, with a session's start and stop weighed in
ROUNDS = 3


def _prefilled(channel: str, messages) -> can.BusABC:
    """A virtual bus holding `messages` in its receive queue: what `send()` from another
    virtual bus puts there, minus the per-frame deepcopy (18 us/frame, which made the
    prefill the bulk of the benchmark's time); every consumer here only reads them."""
    rx = can.Bus(interface="virtual", channel=channel)
    put = rx.queue.put_nowait
    for msg in messages:
        put(msg)
    return rx


def _bare(messages, primitive: bool = False) -> float:
    """`bus.recv()` N times (or, with `primitive`, the `_recv_internal` call the logger's
    receive thread makes, for the logger's cost over the same call)."""
    bus = _prefilled("bench-bare", messages)
    recv, n = (bus._recv_internal if primitive else bus.recv), len(messages)
    start = time.perf_counter()
    for _ in range(n):
        recv(1.0)
    elapsed = time.perf_counter() - start
    bus.shutdown()
    return n / elapsed


def _rigval(messages, out: Path, decode: bool = True, live_rrd: Path | None = None) -> float:
    bus = _prefilled("bench-rigval", messages)
    config = BusConfig(name="can0", interface="virtual", channel="bench-rigval",
                       bitrate=1_000_000, dbc=[rig_dbc_path()])
    receiver = BusReceiver(config, bus=bus)
    live = None
    if live_rrd is not None:  # what `rigval log --rerun FILE.rrd` adds
        from rigval.acquisition.live_view import RerunLiveSink

        live = RerunLiveSink({"can0": load_dbc(rig_dbc_path())}, rrd_path=live_rrd)
    session = LoggingSession([config], SessionOptions(out=out, decode=decode),
                             receivers=[receiver], status=False,
                             block_sinks=[live.push] if live else None)
    n = len(messages)

    def stop_when_all_received():
        while receiver.received < n:
            time.sleep(0.02)  # coarse: a busy watcher would steal the GIL from the logger
        session.stop()

    watcher = threading.Thread(target=stop_when_all_received, daemon=True)
    start = time.perf_counter()
    watcher.start()
    written = session.run()
    elapsed = time.perf_counter() - start
    if live is not None:
        live.close()
    assert written == n, (written, n)
    return n / elapsed


def _blf(messages, out: Path) -> float:
    bus = _prefilled("bench-blf", messages)
    writer = can.BLFWriter(str(out))
    done = threading.Event()
    n = len(messages)

    class _Count(can.Listener):
        seen = 0

        def on_message_received(self, msg):
            self.seen += 1
            if self.seen == n:
                done.set()

    start = time.perf_counter()
    notifier = can.Notifier(bus, [writer, _Count()], timeout=0.1)
    done.wait(120)
    notifier.stop()  # also stops (closes) the BLF writer
    elapsed = time.perf_counter() - start
    bus.shutdown()
    return n / elapsed


def run() -> dict:
    frames = rig_traffic(N_FRAMES / (8600 * 4) + 1, buses=4)
    messages = messages_from_frames(frames)[:N_FRAMES]
    for m in messages:  # as the virtual bus delivers them
        m.channel, m.is_rx = "bench", True
    rates: dict[str, list[float]] = {"bare": [], "bare_primitive": [], "rigval": [],
                                     "rigval_no_decode": [],
                                     "rigval_rerun": [], "can_logger_blf": []}
    with tempfile.TemporaryDirectory() as tmp:
        for k in range(ROUNDS):
            rates["bare"].append(_bare(messages))
            rates["bare_primitive"].append(_bare(messages, primitive=True))
            rates["rigval"].append(_rigval(messages, Path(tmp) / f"r{k}.mcap"))
            rates["rigval_no_decode"].append(
                _rigval(messages, Path(tmp) / f"n{k}.mcap", decode=False))
            rates["rigval_rerun"].append(
                _rigval(messages, Path(tmp) / f"v{k}.mcap", live_rrd=Path(tmp) / f"v{k}.rrd"))
            rates["can_logger_blf"].append(_blf(messages, Path(tmp) / f"b{k}.blf"))
    med = {k: statistics.median(v) for k, v in rates.items()}
    vs_bare = med["rigval"] / med["bare"]
    vs_blf = med["rigval"] / med["can_logger_blf"]
    return {
        "frames": len(messages),
        "bare_recv_frames_per_s": round(med["bare"]),
        "rigval_frames_per_s": round(med["rigval"]),
        "rigval_no_decode_frames_per_s": round(med["rigval_no_decode"]),
        "can_logger_blf_frames_per_s": round(med["can_logger_blf"]),
        "ratio_vs_bare_recv": round(vs_bare, 3),
        "ratio_vs_can_logger_blf": round(vs_blf, 3),
        "ratio_vs_bare_recv_no_decode": round(med["rigval_no_decode"] / med["bare"], 3),
        # the logger receives through `_recv_internal` (bus_receiver.receive_primitive):
        # what logging costs over that same call
        "bare_recv_internal_frames_per_s": round(med["bare_primitive"]),
        "ratio_vs_bare_recv_internal": round(med["rigval"] / med["bare_primitive"], 3),
        # `rigval log --rerun FILE.rrd` (the live view must not slow reception)
        "rigval_rerun_frames_per_s": round(med["rigval_rerun"]),
        "ratio_rerun_vs_plain": round(med["rigval_rerun"] / med["rigval"], 3),
        "goal": "ratio_vs_bare_recv >= 0.9 and ratio_vs_can_logger_blf >= 1.0",
        "meets_goal": vs_bare >= 0.9 and vs_blf >= 1.0,
    }
