"""Put frames back on a python-can bus with their original spacing (`rigval replay`), and
the paced sender the live virtual rig uses.

Frame i is due `(t_i - t_0) / speed` after the start, t_0 the first frame of the whole
recording or session (one clock across its parts, blocks and segments); the sender sleeps
until the next frame is due and sends every frame that is due in one go, so pacing errors do
not accumulate. The frames are read part by part as they are sent (`ReplaySource`), and
python-can Messages are built a block at a time just ahead of sending.
"""

import sys
import threading
import time
from collections.abc import Iterable, Iterator, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import can
import numpy as np

from rigval.acquisition.interchange.messages import to_messages
from rigval.acquisition.raw_frames import FLAG_ERROR, FLAG_FD, RawFrames
from rigval.acquisition.recording_reader import bus_config
from rigval.acquisition.session_files import open_session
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


class SentOnce(can.Message):
    """A Message built for one send and dropped after it, so its deep copy is itself:
    python-can's `virtual` bus deep-copies each Message it sends (~12 of the ~20 us a frame
    of the live virtual rig cost), which guards a sender reusing its Message; this one does
    not. Every recipient on a virtual channel gets the same object (received, read-only)."""

    __slots__ = ()

    def __deepcopy__(self, memo: dict | None) -> "SentOnce":
        return self


def send_frames(bus: can.BusABC, frames: RawFrames | Iterable[RawFrames], *,
                speed: float = 1.0, loop: bool = False, stop: threading.Event | None = None,
                status: bool = False, label: str = "replay") -> SendStats:
    """Send `frames` on `bus`, spaced as their timestamps / speed: one RawFrames, or its
    parts one after another (each time-sorted, each after the one before: e.g. a
    generator of windows, or a `ReplaySource`), read as they are sent.

    Every frame is due at its time after the first frame's, on one clock for all parts.
    With `loop`, start over after the last frame (one median frame gap of the first part
    later) until `stop` is set: the parts are iterated anew, so they must be re-iterable
    (a RawFrames, a list, a `ReplaySource`). Each Message keeps its frame's timestamp
    (epoch seconds); FD frames carry their data length as `dlc` (python-can's convention,
    checked by e.g. udp_multicast).
    """
    if not (speed > 0 and np.isfinite(speed)):
        raise RigvalError(f"--speed must be > 0, got {speed}")
    parts = [frames] if isinstance(frames, RawFrames) else frames
    if loop and iter(parts) is parts:
        raise ValueError("send_frames(loop=True) needs parts it can iterate again")
    stats = SendStats()
    stop = stop or threading.Event()
    clock = _Clock(speed)
    while not stop.is_set():
        sent = False
        for part in parts:
            if len(part) and not _send_part(bus, part, clock, stats, stop, status, label):
                return stats
            sent = sent or len(part) > 0
        if not sent:
            break
        stats.passes += 1
        if not loop:
            break
        clock.next_pass()
    if status and sys.stderr.isatty():
        sys.stderr.write("\n")
    return stats


class _Clock:
    """When each frame is due (perf_counter seconds): its time after the pass's first frame
    / speed, each pass starting one median frame gap after the last frame of the one
    before."""

    def __init__(self, speed: float):
        self.speed = speed
        self.start: float | None = None  # perf_counter of the pass's first frame
        self.first_ns: int | None = None  # the pass's first frame time
        self.last_ns = 0
        self.gap_s = 0.0
        self.last_status = time.perf_counter()

    def due(self, timestamp_ns: np.ndarray) -> np.ndarray:
        """Due times of a part's frames (the first part of the first pass starts the clock)."""
        if self.start is None:
            self.start = time.perf_counter()
            if timestamp_ns.size > 1:
                self.gap_s = float(np.median(np.diff(timestamp_ns))) / 1e9 / self.speed
        if self.first_ns is None:
            self.first_ns = int(timestamp_ns[0])
        self.last_ns = int(timestamp_ns[-1])
        return self.start + self.recording_s(timestamp_ns) / self.speed

    def recording_s(self, timestamp_ns):
        """Seconds of recording since the pass's first frame."""
        return (timestamp_ns - self.first_ns) / 1e9

    def next_pass(self) -> None:
        self.start += (self.last_ns - self.first_ns) / 1e9 / self.speed + self.gap_s
        self.first_ns = None


def _send_part(bus: can.BusABC, frames: RawFrames, clock: _Clock, stats: SendStats,
               stop: threading.Event, status: bool, label: str) -> bool:
    """Send one time-sorted part when its frames are due; False when `stop` was set."""
    n = len(frames)
    due_all = clock.due(frames.timestamp_ns)
    send = bus.send
    for lo in range(0, n, BLOCK_FRAMES):
        hi = min(lo + BLOCK_FRAMES, n)
        messages = to_messages(frames.take(slice(lo, hi)), SentOnce)
        due = due_all[lo:hi]
        i = 0
        while i < hi - lo:
            if stop.is_set():
                return False
            now = time.perf_counter()
            wait = due[i] - now
            if wait > 0:
                time.sleep(min(wait, 0.05))
                continue
            stats.max_late_s = max(stats.max_late_s, -wait)
            j = max(i + int(np.searchsorted(due[i:], now, side="right")), i + 1)
            for msg in messages[i:j]:
                try:
                    send(msg)
                    stats.sent += 1
                except can.CanError as exc:
                    stats.skipped += 1
                    if len(stats.errors) < 5:
                        stats.errors.append(" ".join(str(exc).split()))
            i = j
            if status and now - clock.last_status >= STATUS_PERIOD_S:
                clock.last_status = now
                end = "\r" if sys.stderr.isatty() else "\n"
                at_s = float(clock.recording_s(frames.timestamp_ns[lo + i - 1]))
                sys.stderr.write(f"{label}: {stats.sent} frames, {at_s:8.1f} s of recording{end}")
                sys.stderr.flush()
    return True


class ReplaySource:
    """The frames of a recording or a rotated session (one bus, or all) for `send_frames`:
    in time order a block or so at a time, read anew from the first block on every
    iteration (a --loop pass), never all at once."""

    def __init__(self, paths: "str | Path | Sequence[str | Path]", bus: str | None = None,
                 error_frames: bool = True, allow_gaps: bool = False):
        self.session = open_session(paths, allow_gaps=allow_gaps)
        self.bus = bus
        self.error_frames = error_frames

    def __iter__(self) -> Iterator[RawFrames]:
        for part in self.session.iter_frames(self.bus):
            if not self.error_frames:
                part = part.take((part.flags & FLAG_ERROR) == 0)
            if len(part):
                yield part

    def first(self) -> RawFrames:
        """The first part (RigvalError if there is nothing to replay)."""
        for part in self:
            return part
        raise RigvalError(f"{self.session.label}: no frames to replay")

    def needs_fd(self) -> bool:
        """Whether the bus must be opened for CAN FD: a replayed bus was configured FD when
        recorded, or the first part holds FD frames."""
        first = self.first()
        config = bus_config(self.session.first_index)
        return needs_fd(first) or any(c.get("fd") == "true" for name, c in config.items()
                                      if self.bus in (None, name))


def needs_fd(frames: RawFrames) -> bool:
    return bool(np.any(frames.flags & FLAG_FD))
