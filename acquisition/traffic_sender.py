"""Send paced test traffic on any python-can bus: `python -m rigval.acquisition.traffic_sender`.

Each frame carries its sequence number in bytes 0-3 (little-endian uint32), so a recording
can be checked for lost or duplicated frames. Used by the tests and the udp_zero_loss
benchmark; also handy to check a logger set-up on a real bus.
"""

import argparse
import sys
import time

import can


def send(bus: can.BusABC, count: int, rate_hz: float, arbitration_id: int = 0x123,
         fd: bool = False, burst_s: float = 0.001) -> float:
    """Send `count` frames at `rate_hz` in bursts of `burst_s`; returns the seconds taken."""
    msg = can.Message(arbitration_id=arbitration_id, data=bytearray(64 if fd else 8),
                      is_extended_id=False, is_fd=fd, bitrate_switch=fd)
    data, transmit = msg.data, bus.send  # one Message, its sequence bytes updated in place
    per_burst = max(1, round(rate_hz * burst_s))
    start = time.perf_counter()
    sent = 0
    while sent < count:
        for _ in range(min(per_burst, count - sent)):
            data[0:4] = sent.to_bytes(4, "little")
            transmit(msg)
            sent += 1
        delay = start + sent / rate_hz - time.perf_counter()
        if delay > 0:
            time.sleep(delay)
    return time.perf_counter() - start


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--interface", required=True)
    p.add_argument("--channel", required=True)
    p.add_argument("--count", type=int, required=True)
    p.add_argument("--rate", type=float, default=1000.0, help="frames per second")
    p.add_argument("--fd", action="store_true")
    p.add_argument("--start-delay", type=float, default=0.0, help="wait S s before sending")
    args = p.parse_args(argv)
    with can.Bus(interface=args.interface, channel=args.channel, fd=args.fd) as bus:
        time.sleep(args.start_delay)
        seconds = send(bus, args.count, args.rate, fd=args.fd)
    sys.stdout.write(f"sent {args.count} {seconds:.3f}\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
