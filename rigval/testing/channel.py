"""The channel between the replay and the code under test: its bus on the in-process
virtual channel (`ReplayBus`), taking what it sent, and the send side of the paced real-time
sender (`Router`, `Echoes`)."""

import copy
import queue as queue_module
import threading
import time
from collections import Counter
from collections.abc import Callable, Iterator

import can
from can.interfaces.virtual import VirtualBus

from rigval.acquisition.raw_frames import RawFrames


def received(bus: can.BusABC) -> list[can.Message]:
    """Every Message waiting on `bus`: a virtual bus's queue emptied under one lock."""
    if not isinstance(bus, VirtualBus):
        return list(iter(lambda: bus.recv(0), None))
    queue = bus.queue
    if not queue.queue:
        return []
    with queue.mutex:
        out = list(queue.queue)
        queue.queue.clear()
        queue.unfinished_tasks = 0
    return out


class ReplayBus(VirtualBus):
    """The code under test's bus on the in-process virtual channel: python-can's
    `virtual` bus, whose `send` gives each listener a shallow copy of the Message (its
    own deep copy costs ~60 us a frame, most of a lockstep step) and whose `recv(0)`
    does not wait on a lock when nothing is there and skips what the filters refuse."""

    def send(self, msg: can.Message, timeout: float | None = None) -> None:
        self._check_if_open()
        stamp = time.time()
        for queue in self.channel:
            if queue is self.queue and not self.receive_own_messages:
                continue
            out = copy.copy(msg)
            out.timestamp, out.is_rx = stamp, queue is not self.queue
            queue.put(out, block=True, timeout=timeout)

    def _recv_internal(self, timeout: float | None) -> tuple[can.Message | None, bool]:
        """The next queued Message that passes the filters, without waiting on the queue's
        lock when one is there; else python-can's wait. (python-can's recv(0) returns None
        as soon as the first queued Message fails the filters, however many pass after.)"""
        self._check_if_open()
        while self.queue.queue:
            try:
                msg = self.queue.get_nowait()
            except queue_module.Empty:
                break
            if self._matches_filters(msg):
                return msg, True
        if timeout == 0:
            return None, True
        return super()._recv_internal(timeout)


class Router:
    """A send target for the paced sender: each Message to its bus's player (the sender
    builds Messages with channel = the index into the current part's bus names)."""

    def __init__(self, players: dict[str, can.BusABC], echoes: "Echoes"):
        self.players = players
        self.echoes = echoes
        self.names: list[str] = []

    def parts(self, parts: Iterator[RawFrames], started: Callable[[], None]
              ) -> Iterator[RawFrames]:
        """`parts`, noting each one's bus names; `started()` just before the first goes
        to the sender, whose clock starts then."""
        for i, part in enumerate(parts):
            self.names = part.bus_names
            if i == 0:
                started()
            yield part

    def send(self, msg: can.Message, timeout: float | None = None) -> None:
        bus = self.names[msg.channel]
        self.echoes.sent(bus, msg)
        self.players[bus].send(msg)


class Echoes:
    """The frames the player sent on a network interface (udp_multicast, socketcan), which
    come back to its own socket: each is dropped once from what the code under test sent."""

    def __init__(self):
        self._pending: Counter = Counter()
        self._lock = threading.Lock()

    @staticmethod
    def _key(bus: str, msg: can.Message) -> tuple:
        return bus, msg.arbitration_id, msg.is_extended_id, bytes(msg.data)

    def sent(self, bus: str, msg: can.Message) -> None:
        with self._lock:
            self._pending[self._key(bus, msg)] += 1

    def is_echo(self, bus: str, msg: can.Message) -> bool:
        key = self._key(bus, msg)
        with self._lock:
            if self._pending[key] > 0:
                self._pending[key] -= 1
                return True
            del self._pending[key]
        return False
