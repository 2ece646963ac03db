"""Child process of the crash tests: a paced sender thread on a python-can virtual bus and
`rigval log` on the same bus, in one process (the virtual bus does not cross processes).

Usage: python logger_child.py CHANNEL RATE_HZ [rigval log arguments...]
With SEND_COUNT=N in the environment the sender stops after N frames and prints "sent N".
"""

import os
import sys
import threading
import time

import can
from can.interfaces import virtual

from rigval.acquisition.traffic_sender import send
from rigval.cli.main import main


def _wait_for_listener(channel: str, timeout_s: float = 60.0) -> None:
    """Until the logger has opened its end of the virtual bus (frames sent before that are
    lost; a fixed sleep was too short on a loaded machine)."""
    deadline = time.monotonic() + timeout_s
    while len(virtual.channels.get(channel, ())) < 2 and time.monotonic() < deadline:
        time.sleep(0.01)


def _sender(channel: str, rate_hz: float) -> None:
    bus = can.Bus(interface="virtual", channel=channel)
    _wait_for_listener(channel)
    count = int(os.environ.get("SEND_COUNT", 1 << 31))
    send(bus, count, rate_hz)
    print(f"sent {count}", flush=True)


if __name__ == "__main__":
    channel, rate = sys.argv[1], float(sys.argv[2])
    threading.Thread(target=_sender, args=(channel, rate), daemon=True).start()
    sys.exit(main(["log", "--interface", "virtual", "--channel", channel, *sys.argv[3:]]))
