"""An example device under test: a small TCU. It listens for the vehicle speed and the
accelerator pedal (VCU_Driver), runs a shift schedule from a rigval schedule TOML and sends
its gear request every 10 ms (TCU_Status: TargetGear, and Gear once the shift is done).

In a test: `Tcu(replay.bus, "economic.toml")` and `replay.run(tcu.step)` (docs/testing.md).
As a program (a SIL binary's stand-in, e.g. on udp_multicast inside a network namespace):
    python tcu.py --schedule economic.toml --interface udp_multicast --channel 239.74.163.2
"""

import argparse
import sys
import time
from pathlib import Path

import can

from rigval.acquisition.dbc import load_dbc
from rigval.sims.shift_schedule import decide_scalar, load_schedule

HERE = Path(__file__).resolve().parent
RIG_DBC = HERE.parents[1] / "acquisition" / "dbc" / "rig.dbc"
PERIOD_S = 0.01
SPEED_FILTER_TAU_S = 0.5  # low-pass of the noisy wheel-speed signal
SPEED_GUARD_KMH = 0.5  # speed read this much low: no up-shift on sensor noise at a line
MIN_SHIFT_INTERVAL_S = 2.0  # inhibit after a shift (stops hunting)
SHIFT_DURATION_S = 0.6  # TargetGear -> Gear: the clutch handover


class Tcu:
    """The TCU on a python-can bus; `step(t)` reads what arrived, decides, sends."""

    def __init__(self, bus: can.BusABC, schedule: str | Path, dbc: str | Path = RIG_DBC,
                 filters: bool = True):
        self.bus = bus
        self.schedule = load_schedule(schedule)
        self._lines = self.schedule.compiled()  # for rigval's compiled decide_scalar
        decide_scalar(1, self.schedule.n_gears, 0.0, 0.0, *self._lines)  # compiled now, not
        # at the first frame: a late first decision would shift the first shift
        db = load_dbc(dbc)
        self.driver = db.get_message_by_name("VCU_Driver")
        self.status = db.get_message_by_name("TCU_Status")
        if filters:  # python-can's recv(0) stops at the first frame they refuse: not on a
            # network bus, where frames of other IDs arrive in between
            bus.set_filters([{"can_id": self.driver.frame_id, "can_mask": 0x7FF,
                              "extended": False}])
        self.gear = self.target = 1
        self.speed_kmh: float | None = None
        self.last_frame_s: float | None = None
        self.last_shift_s = -MIN_SHIFT_INTERVAL_S
        self.next_send_s = 0.0
        self.counter = 0
        self._payloads: dict[tuple, bytes] = {}

    def step(self, t: float) -> None:
        """Handle the frames received by time t (seconds), then send TCU_Status if due."""
        while (msg := self.bus.recv(0)) is not None:
            if msg.arbitration_id == self.driver.frame_id and not msg.is_error_frame:
                self._on_driver(msg, t)
        if self.target != self.gear and t - self.last_shift_s >= SHIFT_DURATION_S:
            self.gear = self.target
        if t + 1e-9 >= self.next_send_s:
            self.next_send_s = t + PERIOD_S
            self.bus.send(can.Message(arbitration_id=self.status.frame_id, is_extended_id=False,
                                      data=self._payload()))
            self.counter = (self.counter + 1) % 16

    def _on_driver(self, msg: can.Message, t: float) -> None:
        signals = self.driver.decode(msg.data, decode_choices=False)
        v, pedal = float(signals["VehicleSpeed"]), float(signals["AccelPedal"]) / 100.0
        if self.speed_kmh is None:
            self.speed_kmh = v
        else:
            dt_s = max(msg.timestamp - self.last_frame_s, 0.0)
            self.speed_kmh += min(dt_s / SPEED_FILTER_TAU_S, 1.0) * (v - self.speed_kmh)
        self.last_frame_s = msg.timestamp
        if self.target == self.gear and t - self.last_shift_s >= MIN_SHIFT_INTERVAL_S:
            want = decide_scalar(self.gear, self.schedule.n_gears,
                                 self.speed_kmh - SPEED_GUARD_KMH, pedal, *self._lines)
            if want != self.gear:
                self.target, self.last_shift_s = want, t

    def _payload(self) -> bytes:
        key = (self.gear, self.target, self.counter)
        if key not in self._payloads:
            self._payloads[key] = bytes(self.status.encode({
                "Gear": self.gear, "TargetGear": self.target,
                "ShiftInProgress": int(self.gear != self.target), "Clutch1State": 0,
                "Clutch2State": 0, "ShiftPhase": 0, "TCU_Counter": self.counter}))
        return self._payloads[key]


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--schedule", default=str(HERE / "economic.toml"))
    parser.add_argument("--interface", default="udp_multicast")
    parser.add_argument("--channel", required=True)
    parser.add_argument("--seconds", type=float, default=None, help="stop after this long")
    args = parser.parse_args(argv)
    with can.Bus(interface=args.interface, channel=args.channel, fd=True) as bus:
        tcu = Tcu(bus, args.schedule, filters=False)
        start = time.monotonic()
        while args.seconds is None or time.monotonic() - start < args.seconds:
            tcu.step(time.monotonic() - start)
            time.sleep(PERIOD_S / 2)
    return 0


if __name__ == "__main__":
    sys.exit(main())
