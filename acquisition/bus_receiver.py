"""Per-bus receive thread: the bus's receive call into a bounded list, nothing else on that path.

The writer drains the queue in blocks, so reception never waits on disk. Frames arriving
while the queue is full are counted as lost. A bus that fails (unplugged adapter, driver
error) is closed and reopened with exponential back-off; the session goes on.
"""

import contextlib
import os
import socket
import sys
import threading
import time
from collections.abc import Callable

import can

from rigval.acquisition.rig_profile import BusConfig
from rigval.base.errors import RigvalError

EPOCH_WINDOW_S = 86400.0  # a timestamp within a day of the host clock is taken as epoch time
BACKOFF_S = (0.2, 0.5, 1.0, 2.0, 5.0)
RECEIVE_BUFFER_BYTES = 32 << 20  # ~0.5 s of 50k frames/s of UDP; capped by rmem_max without CAP_NET_ADMIN
_BURST = 256  # frames received between two checks of the stop flag and the queue bound
RECV_TIMEOUT_S = 0.02  # an idle bus: how soon the thread sees stop() (the session waits for it)


def open_bus(config: BusConfig) -> can.BusABC:
    """Open the python-can bus of `config`; RigvalError (one line) for a bad interface."""
    try:
        return can.Bus(**config.bus_kwargs())
    except (can.exceptions.CanInterfaceNotImplementedError, NotImplementedError) as exc:
        known = ", ".join(sorted(can.interfaces.VALID_INTERFACES))
        detail = str(exc).splitlines()[0] if str(exc) else ""
        if config.interface not in can.interfaces.VALID_INTERFACES:
            raise RigvalError(f"bus {config.name!r}: unknown interface {config.interface!r} "
                              f"(python-can knows: {known})") from None
        raise RigvalError(f"bus {config.name!r}: interface {config.interface!r} "
                          f"unavailable: {detail}") from None
    except (can.CanError, OSError, ValueError, TypeError, ImportError) as exc:
        text = " ".join(str(exc).split()) or type(exc).__name__
        raise RigvalError(f"bus {config.name!r} ({config.interface} {config.channel}): "
                          f"cannot open: {text}") from None


SO_RCVBUFFORCE = getattr(socket, "SO_RCVBUFFORCE", 33)  # Linux <asm-generic/socket.h>
# Linux <linux/in.h>, <linux/in6.h>: deliver only the groups this socket joined
IP_MULTICAST_ALL = getattr(socket, "IP_MULTICAST_ALL", 49)
IPV6_MULTICAST_ALL = getattr(socket, "IPV6_MULTICAST_ALL", 29)


def _with_bus_socket(bus: can.BusABC, action: Callable[[socket.socket], object]) -> object:
    """`action(sock)` on a duplicate of the bus's socket; None for a bus without a socket
    or when the kernel refuses (the bus keeps its defaults)."""
    try:
        fd = bus.fileno()
    except (NotImplementedError, AttributeError, OSError):
        return None
    if not isinstance(fd, int) or fd < 0:
        return None
    try:
        with socket.socket(fileno=os.dup(fd)) as sock:
            return action(sock)
    except OSError:
        return None


def enlarge_receive_buffer(bus: can.BusABC, size_bytes: int = RECEIVE_BUFFER_BYTES
                           ) -> int | None:
    """Ask the kernel for a larger receive buffer on socket-based buses (socketcan,
    udp_multicast), so a short stall of this process does not drop frames in the kernel.

    Returns the bytes granted (Linux reports twice what it books for data; this is that
    half), or None for a bus without a socket."""
    def enlarge(sock: socket.socket) -> int:
        try:  # past net.core.rmem_max where the process may (CAP_NET_ADMIN, e.g. root)
            sock.setsockopt(socket.SOL_SOCKET, SO_RCVBUFFORCE, size_bytes)
        except OSError:
            sock.setsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF, size_bytes)
        return sock.getsockopt(socket.SOL_SOCKET, socket.SO_RCVBUF) // 2

    return _with_bus_socket(bus, enlarge)


def receive_own_group_only(bus: can.BusABC) -> bool:
    """Make a udp_multicast bus's socket deliver only its own group's datagrams.

    Every udp_multicast bus binds the same port, and Linux hands each such socket the
    datagrams of every group any socket of the host joined (IP_MULTICAST_ALL is on by
    default): two buses of one session would each record both. True when the socket now
    receives only its group (False: the kernel refused)."""
    if not sys.platform.startswith("linux"):
        return True  # a Linux option; BSD and macOS check each socket's groups already

    def isolate(sock: socket.socket) -> bool:
        if sock.family == socket.AF_INET6:
            sock.setsockopt(socket.IPPROTO_IPV6, IPV6_MULTICAST_ALL, 0)
        else:
            sock.setsockopt(socket.IPPROTO_IP, IP_MULTICAST_ALL, 0)
        return True

    return bool(_with_bus_socket(bus, isolate))


def receive_primitive(bus: can.BusABC) -> Callable[[float], tuple[can.Message | None, bool]]:
    """The bus's own receive call, `timeout -> (message or None, already filtered)`.

    python-can's `BusABC.recv()` wraps each interface's `_recv_internal()` (the documented
    extension point every interface implements) in a timeout loop, a filter check and a log
    call: 1.4 of the 4.3 us a frame costs on the virtual bus. The logger calls
    `_recv_internal()` directly and applies `BusABC._matches_filters` itself, as `recv()`
    does; an interface that overrides `recv()` keeps its own.
    """
    if type(bus).recv is can.BusABC.recv:
        return bus._recv_internal
    return lambda timeout: (bus.recv(timeout), True)


def _shutdown(bus: can.BusABC) -> None:
    """Close a bus; a failing driver must not stop the session's shutdown."""
    with contextlib.suppress(Exception):
        bus.shutdown()


class BusReceiver:
    """Receives one bus on a daemon thread into `queue` (bounded by `max_queue`, checked
    every `_BURST` frames, so it may overshoot by that many)."""

    def __init__(self, config: BusConfig, max_queue: int = 1_000_000,
                 log: Callable[[str], None] | None = None, bus: can.BusABC | None = None):
        self.config = config
        self.name = config.name
        self.queue: list[can.Message] = []  # appended by the receive thread, cut by drain()
        self.host_times: list[int] | None = None  # set when the interface clock is not epoch
        self.max_queue = max_queue
        self._taken = 0  # frames handed to the writer by drain()
        self.lost = 0
        self.reconnects = 0
        self.connected = True
        self.last_error = ""
        self._log = log or (lambda text: None)
        self._warned_buffer = False
        self._bus = bus if bus is not None else self._open()
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name=f"rx-{self.name}", daemon=True)

    def start(self) -> None:
        self._thread.start()

    def _open(self) -> can.BusABC:
        """Open the bus with the large receive buffer (say so once if the kernel caps it);
        a udp_multicast bus receives only its own group."""
        bus = open_bus(self.config)
        if self.config.interface == "udp_multicast" and not receive_own_group_only(bus):
            self._log(f"bus {self.name}: cannot restrict the socket to group "
                      f"{self.config.channel}; frames other buses of this host receive on "
                      "the same port may be recorded here too")
        granted = enlarge_receive_buffer(bus)
        if granted is not None and granted < RECEIVE_BUFFER_BYTES and not self._warned_buffer:
            self._warned_buffer = True
            self._log(f"bus {self.name}: the kernel capped the receive buffer at "
                      f"{granted / 2**20:.1f} MiB (net.core.rmem_max), not "
                      f"{RECEIVE_BUFFER_BYTES >> 20} MiB; at high frame rates a stall of this "
                      f"process may drop frames: `sysctl -w net.core.rmem_max="
                      f"{RECEIVE_BUFFER_BYTES}` or log as root")
        return bus

    def stop(self, timeout_s: float = 2.0) -> None:
        self._stop.set()
        if self._thread.is_alive():
            self._thread.join(timeout_s)
        if self._bus is not None:
            _shutdown(self._bus)

    def _run(self) -> None:
        while not self._stop.is_set():
            try:
                self._receive_loop()
            except Exception as exc:  # noqa: BLE001 - any driver failure: reopen, keep the session
                self.connected = False
                self.last_error = " ".join(str(exc).split()) or type(exc).__name__
                self._log(f"bus {self.name}: {self.last_error}; reconnecting")
                self._reconnect()

    def _receive_loop(self) -> None:
        bus, queue, stop = self._bus, self.queue, self._stop
        recv, matches = receive_primitive(bus), bus._matches_filters
        append, cap = queue.append, self.max_queue
        first = None
        while first is None and not stop.is_set():
            first, filtered = recv(RECV_TIMEOUT_S)
            if first is not None and not (filtered or matches(first)):
                first = None
        if first is None:
            return
        if self.host_times is None and abs(first.timestamp - time.time()) > EPOCH_WINDOW_S:
            self.host_times = []
        if self.host_times is not None:
            self._receive_host_stamped(first, recv, matches)
            return
        append(first)
        while not stop.is_set():
            if len(queue) >= cap:  # full: count what arrives until the writer drains
                msg, filtered = recv(RECV_TIMEOUT_S)
                if msg is not None and (filtered or matches(msg)):
                    self.lost += 1
                continue
            unfiltered = bus._filters is None  # re-read per burst: set_filters() may change it
            for _ in range(_BURST):  # the hot path: one receive, one append (atomic in the GIL)
                msg, filtered = recv(RECV_TIMEOUT_S)
                if msg is None:
                    break
                if filtered or unfiltered or matches(msg):
                    append(msg)

    def _receive_host_stamped(self, first: can.Message, recv, matches) -> None:
        queue, times, stop = self.queue, self.host_times, self._stop
        now = time.time_ns
        msg, filtered = first, True
        while True:
            if msg is not None and (filtered or matches(msg)):
                if len(queue) < self.max_queue:
                    times.append(now())  # before the frame: drain() never sees a frame without
                    queue.append(msg)
                else:
                    self.lost += 1
            if stop.is_set():
                return
            msg, filtered = recv(RECV_TIMEOUT_S)

    def _reconnect(self) -> None:
        _shutdown(self._bus)
        attempt = 0
        while not self._stop.is_set():
            delay = BACKOFF_S[min(attempt, len(BACKOFF_S) - 1)]
            if self._stop.wait(delay):
                return
            attempt += 1
            try:
                self._bus = self._open()
            except RigvalError as exc:
                self.last_error = str(exc)
                continue
            self.reconnects += 1
            self.connected = True
            self._log(f"bus {self.name}: reconnected after {attempt} attempt(s)")
            return

    @property
    def received(self) -> int:
        """Frames received from the bus so far (queued, handed over or lost)."""
        return self._taken + len(self.queue) + self.lost

    def drain(self) -> tuple[list[can.Message], list[int] | None, int]:
        """Take every queued frame: (messages, host times or None, frames lost so far).

        A slice and a `del` of the list, each atomic under the GIL while the receive thread
        appends: no lock, no per-frame pop."""
        queue = self.queue
        n = len(queue)
        msgs = queue[:n]
        del queue[:n]
        self._taken += n
        times = None
        if self.host_times is not None:
            times = self.host_times[:n]
            del self.host_times[:n]
        return msgs, times, self.lost
