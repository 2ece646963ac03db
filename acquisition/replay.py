"""Put frames back on a python-can bus with their original spacing (`rigval replay`), and
the paced sender the live virtual rig uses.

Frame i is due `(t_i - t_0) / speed` after the start; the sender sleeps until the next frame
is due and sends every frame that is due in one go, so pacing errors do not accumulate.
python-can Messages are built a block at a time just ahead of sending.
"""

import sys
import threading
import time
from dataclasses import dataclass, field
from pathlib import Path

import can
import numpy as np

from rigval.acquisition.interchange.messages import to_messages
from rigval.acquisition.raw_frames import FLAG_ERROR, FLAG_FD, RawFrames
from rigval.acquisition.recording_reader import read_raw
from rigval.base.errors import RigvalError

BLOCK_FRAMES = 2048  # Messages built per step
STATUS_PERIOD_S = 1.0


@dataclass
class SendStats:
    """What a paced send did: frames sent, skipped (the interface refused them), passes,
    and how late frames went out (seconds of wall clock behind their due time)."""

    sent: int = 0
    skipped: int = 0
    passes: int = 0
    max_late_s: float = 0.0
    errors: list[str] = field(default_factory=list)


def open_send_bus(interface: str, channel: str, *, fd: bool = False,
                  preserve_timestamps: bool = False, **options) -> can.BusABC:
    """A python-can bus to send on; RigvalError (one line) if it cannot be opened.

    `preserve_timestamps` keeps each Message's own timestamp on the in-process `virtual`
    bus (the virtual rig's rig-time stamps); other interfaces stamp at reception.
    """
    kwargs = dict(options, interface=interface, channel=channel)
    if fd:
        kwargs["fd"] = True
    if interface == "virtual" and preserve_timestamps:
        kwargs["preserve_timestamps"] = True
    try:
        return can.Bus(**kwargs)
    except can.exceptions.CanInterfaceNotImplementedError as exc:
        known = ", ".join(sorted(can.interfaces.VALID_INTERFACES))
        if interface not in can.interfaces.VALID_INTERFACES:
            raise RigvalError(f"unknown interface {interface!r} (python-can knows: {known})"
                              ) from None
        raise RigvalError(f"interface {interface!r} unavailable: "
                          f"{str(exc).splitlines()[0] if str(exc) else ''}") from None
    except (can.CanError, OSError, ValueError, TypeError, ImportError) as exc:
        text = " ".join(str(exc).split()) or type(exc).__name__
        raise RigvalError(f"cannot open {interface} channel {channel!r}: {text}") from None


def send_frames(bus: can.BusABC, frames: RawFrames, *, speed: float = 1.0,
                loop: bool = False, stop: threading.Event | None = None,
                status: bool = False, label: str = "replay") -> SendStats:
    """Send `frames` (time-sorted) on `bus`, spaced as their timestamps / speed.

    With `loop`, start over after the last frame (one median frame gap later) until `stop`
    is set. Each Message keeps its frame's timestamp (epoch seconds); FD frames carry their
    data length as `dlc` (python-can's convention, checked by e.g. udp_multicast).
    """
    if not (speed > 0 and np.isfinite(speed)):
        raise RigvalError(f"--speed must be > 0, got {speed}")
    stats = SendStats()
    n = len(frames)
    if n == 0:
        return stats
    stop = stop or threading.Event()
    rel_s = (frames.timestamp_ns - frames.timestamp_ns[0]) / 1e9 / speed
    gap_s = float(np.median(np.diff(rel_s))) if n > 1 else 0.0
    period_s = float(rel_s[-1]) + gap_s
    start = time.perf_counter()
    last_status = start
    send = bus.send
    while not stop.is_set():
        base = start + stats.passes * period_s
        for lo in range(0, n, BLOCK_FRAMES):
            hi = min(lo + BLOCK_FRAMES, n)
            messages = to_messages(frames.take(slice(lo, hi)))
            due = base + rel_s[lo:hi]
            i = 0
            while i < hi - lo:
                if stop.is_set():
                    return stats
                now = time.perf_counter()
                wait = due[i] - now
                if wait > 0:
                    time.sleep(min(wait, 0.05))
                    continue
                stats.max_late_s = max(stats.max_late_s, -wait)
                j = i + int(np.searchsorted(due[i:], now, side="right"))
                for msg in messages[i:max(j, i + 1)]:
                    try:
                        send(msg)
                        stats.sent += 1
                    except can.CanError as exc:
                        stats.skipped += 1
                        if len(stats.errors) < 5:
                            stats.errors.append(" ".join(str(exc).split()))
                i = max(j, i + 1)
                if status and now - last_status >= STATUS_PERIOD_S:
                    last_status = now
                    end = "\r" if sys.stderr.isatty() else "\n"
                    sys.stderr.write(f"{label}: {stats.sent} frames, "
                                     f"{rel_s[lo + i - 1] * speed:8.1f} s of recording{end}")
                    sys.stderr.flush()
        stats.passes += 1
        if not loop:
            break
    if status and sys.stderr.isatty():
        sys.stderr.write("\n")
    return stats


def load_for_replay(path: str | Path, bus: str | None = None,
                    error_frames: bool = True) -> RawFrames:
    """The raw frames of a recording (one bus, or all), for `send_frames`."""
    frames = read_raw(path, bus)
    if len(frames) == 0:
        raise RigvalError(f"{path}: no frames to replay")
    if not error_frames:
        frames = frames.take((frames.flags & FLAG_ERROR) == 0)
    return frames


def needs_fd(frames: RawFrames) -> bool:
    return bool(np.any(frames.flags & FLAG_FD))
