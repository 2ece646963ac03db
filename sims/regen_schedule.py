"""Braking (regeneration) shift schedule: the economic method in the generating quadrant.

The paper's sec 7 leaves it as future work. Along a constant braking torque at the
transmission output, the gear with the higher generating efficiency wins; the lines use the
regen torque as a fraction of the generating envelope in place of the throttle. The step loop
uses it while braking when `simulate(..., braking_schedule="regen")`.
"""

from __future__ import annotations

from rigval.sims.economic_schedule import economic_schedule
from rigval.sims.shift_schedule import ShiftSchedule, register_schedule
from rigval.sims.vehicle import Vehicle


def regen_schedule(vehicle: Vehicle, adjusted: bool = True) -> ShiftSchedule:
    """Economic schedule of the generating quadrant (Figs 4-6 with negative output torque)."""
    return economic_schedule(vehicle, adjusted=adjusted, generating=True)


register_schedule("regen", regen_schedule)
