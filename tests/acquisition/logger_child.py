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

from rigval.acquisition.traffic_sender import send
from rigval.cli.main import main


def _sender(channel: str, rate_hz: float) -> None:
    bus = can.Bus(interface="virtual", channel=channel)
    time.sleep(0.5)  # let the logger open its end of the bus
    count = int(os.environ.get("SEND_COUNT", 1 << 31))
    send(bus, count, rate_hz)
    print(f"sent {count}", flush=True)


if __name__ == "__main__":
    channel, rate = sys.argv[1], float(sys.argv[2])
    threading.Thread(target=_sender, args=(channel, rate), daemon=True).start()
    sys.exit(main(["log", "--interface", "virtual", "--channel", channel, *sys.argv[3:]]))
