"""Play a recorded session to the code under test on a channel private to the test: in
real time x speed (acquisition/replay.py's paced sender), or in lockstep, where the replay
clock advances only when the test's `step(t)` returns (deterministic, no sleeps)."""

import itertools
import math
import os
import threading
import time
from collections.abc import Callable, Iterator, Sequence
from pathlib import Path

import can
import numpy as np

from rigval.acquisition.can_messages import messages_from_frames
from rigval.acquisition.raw_frames import RawFrames
from rigval.acquisition.replay import open_send_bus, send_frames
from rigval.acquisition.session_files import SessionFiles, open_session
from rigval.base.errors import RigvalError
from rigval.testing.capture import Captured, write_capture
from rigval.testing.channel import Echoes, ReplayBus, Router, received

LOCKSTEP_DT_S = 0.01  # the lockstep clock's default step: a 100 Hz controller cycle
READY_TIMEOUT_S = 10.0
_serial = itertools.count(1)

Step = Callable[[float], object]


class Replay:
    """A session ready to play to the code under test. `bus` is its python-can bus (a dict
    bus name -> bus for a session of several buses); `run()` plays it; `captured()` is what
    the code under test sent, as a recording in `out_dir`."""

    def __init__(self, source: "str | Path | Sequence[str | Path] | SessionFiles", *,
                 out_dir: str | Path, speed: float = 1.0, lockstep: bool = False,
                 buses: Sequence[str] | None = None, start_s: float = 0.0,
                 end_s: float | None = None, interface: str = "virtual",
                 channel: "str | dict[str, str] | None" = None):
        if not (speed > 0 and math.isfinite(speed)):
            raise RigvalError(f"rig_replay: speed must be > 0, got {speed}")
        if end_s is not None and end_s <= start_s:
            raise RigvalError(f"rig_replay: end_s ({end_s}) must be after start_s ({start_s})")
        self.session = open_session(source)
        self.buses = _chosen_buses(self.session, buses)
        self.speed, self.lockstep, self.start_s, self.end_s = speed, lockstep, start_s, end_s
        self.interface = interface
        self.channels = _channels(self.buses, interface, channel)
        self.out_dir = Path(out_dir)
        self.origin_ns = _first_frame_ns(self.session, self.buses)
        # the player's side: sends the recorded frames, receives what the code under test sends
        self._players = {b: open_send_bus(interface, ch, fd=True)
                         for b, ch in self.channels.items()}
        # the code under test's side, open before anything is sent: nothing is lost at the start
        self._dut: dict[str, can.BusABC] = {}
        if interface == "virtual":
            self._dut = {b: ReplayBus(channel=ch) for b, ch in self.channels.items()}
        self._sent: dict[str, list[can.Message]] = {b: [] for b in self.buses}
        self._captured: Captured | None = None
        self._echoes = Echoes()
        self._ran = False
        self.wall_start_s: float | None = None  # real time: time.time() of the first frame
        self.frames_sent = 0

    @property
    def bus(self) -> "can.BusABC | dict[str, can.BusABC]":
        """The code under test's bus (its python-can bus; a dict per bus for several)."""
        if not self._dut:  # another interface: opened when first asked for
            self._dut = {b: open_send_bus(self.interface, ch, fd=True)
                         for b, ch in self.channels.items()}
        return self._dut[self.buses[0]] if len(self.buses) == 1 else dict(self._dut)

    @property
    def channel(self) -> "str | dict[str, str]":
        """The private channel(s) to open a bus on (e.g. for a subprocess under test)."""
        return self.channels[self.buses[0]] if len(self.buses) == 1 else dict(self.channels)

    def run(self, step: Step | None = None, dt_s: float | None = None, *,
            ready: Callable[[], bool] | None = None,
            ready_timeout_s: float = READY_TIMEOUT_S) -> "Replay":
        """Play the session once. Lockstep: every `dt_s` of replay time (default 10 ms), send
        the frames due by then, call `step(t)` (t: seconds since the session's first frame)
        and take what the code under test sent, stamped t. Real time: send at their times /
        speed, calling `step(t)` every `dt_s` if given. Playing starts once the code under
        test is listening: `ready()` returns True, or (default) on the in-process `virtual`
        interface at once, on another interface when it has sent its first frame."""
        if self._ran:
            raise RigvalError("rig_replay: a Replay plays once; ask rig_replay for another")
        self._ran = True
        if dt_s is not None and not (dt_s > 0 and math.isfinite(dt_s)):
            raise RigvalError(f"rig_replay: dt_s must be > 0, got {dt_s}")
        self._wait_ready(ready, ready_timeout_s)
        if self.lockstep:
            if step is None:
                raise RigvalError("rig_replay(lockstep=True): run(step) needs the step "
                                  "function that lets the code under test work at time t")
            self._run_lockstep(step, dt_s or LOCKSTEP_DT_S)
        else:
            self._run_real_time(step, dt_s)
        return self

    def captured(self, path: str | Path | None = None) -> Captured:
        """What the code under test sent, written as a rigval recording (default
        `captured.mcap` in the test's tmp dir) that decodes with the session's DBC."""
        if not self._ran:
            raise RigvalError("rig_replay: captured() before run(): nothing was played")
        if self._captured is None or path is not None:
            self._drain(None)
            target = Path(path) if path else self.out_dir / "captured.mcap"
            self._captured = write_capture(target, self._sent, self.session, self.origin_ns)
        return self._captured

    def close(self) -> None:
        for bus in [*self._players.values(), *self._dut.values()]:
            bus.shutdown()
        self._players, self._dut = {}, {}

    # -- playing ---------------------------------------------------------------------
    def _parts(self) -> Iterator[RawFrames]:
        """The session's frames of the chosen buses inside [start_s, end_s], in time order."""
        lo = self.origin_ns + round(self.start_s * 1e9)
        hi = None if self.end_s is None else self.origin_ns + round(self.end_s * 1e9)
        for part in self.session.iter_frames(self.buses):
            ts = part.timestamp_ns
            if hi is not None and ts[0] > hi:
                break
            keep = (ts >= lo) if hi is None else (ts >= lo) & (ts <= hi)
            if keep.all():
                yield part
            elif keep.any():
                yield part.take(keep)

    def _run_lockstep(self, step: Step, dt_s: float) -> None:
        """Send, step, take: frames with t <= t_k go out before step(t_k); what the code under
        test sends during step(t_k) is stamped t_k. Frames due at a part's last step wait
        for the next part (one part ends, the next may hold frames of the same step)."""
        dt_ns = round(dt_s * 1e9)
        start_ns = self.origin_ns + round(self.start_s * 1e9)
        k, pending = 0, []
        for part in self._parts():
            k_of = -((start_ns - part.timestamp_ns) // dt_ns)  # ceil((t - start) / dt)
            last = int(k_of[-1])
            messages = self._deliverable(part)
            lo = 0
            for hi in np.searchsorted(k_of, np.arange(k, last), side="right").tolist():
                self._deliver(pending + messages[lo:hi])
                pending, lo = [], hi
                self._step(step, start_ns + k * dt_ns, self.start_s + k * dt_s)
                k += 1
            pending += messages[lo:]
        self._deliver(pending)
        self._step(step, start_ns + k * dt_ns, self.start_s + k * dt_s)
        while self.end_s is not None and self.start_s + (k + 1) * dt_s <= self.end_s + 1e-9:
            k += 1
            self._step(step, start_ns + k * dt_ns, self.start_s + k * dt_s)

    def _step(self, step: Step, now_ns: int, t_s: float) -> None:
        step(t_s)
        self._drain(now_ns)

    def _deliverable(self, part: RawFrames) -> list[can.Message | None]:
        """The part's Messages for the code under test; on a virtual channel whose one
        listener set filters, only those passing them are built (python-can's rule)."""
        listener = next(iter(self._dut.values()), None)
        filters = getattr(listener, "filters", None) if len(self._dut) == 1 else None
        if not filters:
            return messages_from_frames(part)
        keep = np.zeros(len(part), bool)
        for f in filters:
            hit = ((part.arbitration_id ^ f["can_id"]) & f["can_mask"]) == 0
            if "extended" in f:
                hit &= part.is_extended == bool(f["extended"])
            keep |= hit
        out: list[can.Message | None] = [None] * len(part)
        for i, msg in zip(np.flatnonzero(keep).tolist(), messages_from_frames(part.take(keep)),
                          strict=True):
            out[i] = msg
        return out

    def _deliver(self, messages: list) -> None:
        """Put `messages` on the channel: on the in-process virtual channel straight into
        each listener's queue, one lock per step (python-can's send copies and locks per
        Message), else sent."""
        by_bus: dict[str, list[can.Message]] = {}
        for msg in messages:
            if msg is not None:
                by_bus.setdefault(msg.channel, []).append(msg)
        for bus, batch in by_bus.items():
            player = self._players[bus]
            self.frames_sent += len(batch)
            if self.interface != "virtual":
                for msg in batch:
                    self._echoes.sent(bus, msg)
                    player.send(msg)
                continue
            for queue in player.channel:
                if queue is not player.queue:
                    with queue.mutex:
                        queue.queue.extend(batch)
                        queue.unfinished_tasks += len(batch)
                        queue.not_empty.notify()

    def _drain(self, now_ns: int | None) -> None:
        """Take what the code under test sent so far, stamped `now_ns` (lockstep) or as
        received, on the replay clock (real time)."""
        for bus, player in self._players.items():
            for msg in received(player):
                if self.interface != "virtual" and self._echoes.is_echo(bus, msg):
                    continue
                if now_ns is not None:
                    msg.timestamp = now_ns / 1e9
                elif self.wall_start_s is not None:
                    msg.timestamp = (self.origin_ns + round(self.start_s * 1e9)) / 1e9 + (
                        msg.timestamp - self.wall_start_s) * self.speed
                msg.channel = bus
                self._sent[bus].append(msg)

    def _run_real_time(self, step: Step | None, dt_s: float | None) -> None:
        """The paced sender on a thread; this thread steps (if asked) and takes what the
        code under test sends."""
        router = Router(self._players, self._echoes)
        parts = router.parts(self._parts(), lambda: setattr(self, "wall_start_s", time.time()))
        outcome: list = []

        def send() -> None:
            try:
                outcome.append(send_frames(router, parts, speed=self.speed))
            except BaseException as exc:  # re-raised on the test's thread
                outcome.append(exc)

        sender = threading.Thread(target=send, name="rigval-replay", daemon=True)
        sender.start()
        while self.wall_start_s is None and sender.is_alive():
            time.sleep(0.001)
        if self.wall_start_s is None:
            self.wall_start_s = time.time()
        tick = dt_s or 0.005
        k = 0
        while sender.is_alive():
            if step is not None:
                due = self.wall_start_s + k * tick / self.speed
                wait = due - time.time()
                if wait > 0:
                    time.sleep(wait)
                step(self.start_s + k * tick)
                k += 1
            else:
                sender.join(tick)
            self._drain(None)
        sender.join()
        self._drain(None)
        if isinstance(outcome[0], BaseException):
            raise outcome[0]
        self.frames_sent = outcome[0].sent

    def _wait_ready(self, ready: Callable[[], bool] | None, timeout_s: float) -> None:
        """Block until the code under test listens (see `run`)."""
        if ready is None and self.interface == "virtual":
            return
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            if ready is not None and ready():
                return
            if ready is None:
                for bus, player in self._players.items():
                    msg = player.recv(0.01)
                    if msg is not None:  # its first frame: listening; captured at t = start
                        msg.channel = bus
                        msg.timestamp = (self.origin_ns + round(self.start_s * 1e9)) / 1e9
                        self._sent[bus].append(msg)
                        return
            else:
                time.sleep(0.005)
        raise RigvalError(f"rig_replay: the code under test did not start listening within "
                          f"{timeout_s:g} s on {self.interface} {self.channel}")


def _chosen_buses(session: SessionFiles, buses: Sequence[str] | None) -> list[str]:
    recorded = session.buses()
    if buses is None:
        return recorded
    chosen = [buses] if isinstance(buses, str) else list(buses)
    unknown = [b for b in chosen if b not in recorded]
    if unknown or not chosen:
        raise RigvalError(f"{session.label}: no bus {unknown[0] if unknown else '(none given)'!r}"
                          f" (recorded: {', '.join(recorded)})")
    return chosen


def _channels(buses: list[str], interface: str, channel) -> dict[str, str]:
    """Each bus's channel: given, or a fresh private name on the virtual interface."""
    if isinstance(channel, dict):
        missing = [b for b in buses if b not in channel]
        if missing:
            raise RigvalError(f"rig_replay: no channel given for bus {missing[0]!r}")
        return {b: channel[b] for b in buses}
    if channel is not None:
        if len(buses) > 1:
            raise RigvalError("rig_replay: several buses need a channel each (a dict)")
        return {buses[0]: channel}
    if interface != "virtual":
        raise RigvalError(f"rig_replay: interface {interface!r} needs channel=...")
    run = f"rigval-{os.getpid()}-{next(_serial)}"
    return {b: f"{run}-{b}" for b in buses}


def _first_frame_ns(session: SessionFiles, buses: list[str]) -> int:
    for part in session.iter_frames(buses):
        if len(part):
            return int(part.timestamp_ns[0])
    raise RigvalError(f"{session.label}: no frames to replay")
