"""Simulator of the paper's two-speed DCT electric vehicle (forward-facing, fixed step).

Entry points: `rigval.sims.vehicle.load_vehicle`, `rigval.sims.cycles.load_cycle`,
`rigval.sims.shift_schedule.resolve_schedule`, `rigval.sims.simulate.simulate`, `rigval.sims.accel.accel_time_s`.
The model and its assumptions: docs/model.md.
"""
