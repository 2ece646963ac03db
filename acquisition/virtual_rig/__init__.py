"""The virtual rig: the simulator as the plant, with the rig's differences, and its CAN
traffic per rig.dbc - recorded directly to MCAP or sent on any python-can bus.

See docs/virtual-rig.md. Entry points: `build_run` (plant + traffic, generated window by
window as it is consumed), `record_direct` / `record_rotated` (fixtures, deterministic),
`live.send_traffic` (live, paced by --speed).
"""

from rigval.acquisition.virtual_rig.config import TWO_BUSES, RigConfig
from rigval.acquisition.virtual_rig.session import (
           BUS_NAME,
           FIXTURE_START_NS,
           RigRun,
           build_run,
           record_direct,
           record_rotated,
           session_metadata,
)

__all__ = ["BUS_NAME", "FIXTURE_START_NS", "TWO_BUSES", "RigConfig", "RigRun", "build_run",
           "record_direct", "record_rotated", "session_metadata"]
