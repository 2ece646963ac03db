"""Simulator of the paper's two-speed DCT electric vehicle (forward-facing, fixed step).

Entry points: `sims.vehicle.load_vehicle`, `sims.cycles.load_cycle`,
`sims.shift_schedule.resolve_schedule`, `sims.simulate.simulate`, `sims.accel.accel_time_s`.
The model and its assumptions: docs/model.md.
"""
