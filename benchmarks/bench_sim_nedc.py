"""sim_nedc: one NEDC at dt = 0.01 s (118,000 steps) after warm-up; goal under 0.1 s."""

import statistics
import time

GOAL_SECONDS = 0.1  # the simulator's speed goal (README, Benchmarks)
REPEATS = 7


def run() -> dict:
    from rigval.sims.cycles import load_cycle
    from rigval.sims.shift_schedule import resolve_schedule
    from rigval.sims.simulate import simulate
    from rigval.sims.vehicle import load_vehicle

    vehicle = load_vehicle()
    cycle = load_cycle("nedc")
    schedule = resolve_schedule("general", vehicle)
    simulate(vehicle, cycle, schedule)  # warm-up: numba compile or cache load
    times = []
    for _ in range(REPEATS):
        t0 = time.perf_counter()
        result = simulate(vehicle, cycle, schedule, dt_s=0.01)
        times.append(time.perf_counter() - t0)
    seconds = statistics.median(times)
    steps = result.summary["steps"] - 1
    return {
        "seconds": seconds,
        "us_per_step": seconds / steps * 1e6,
        "steps": steps,
        "min_seconds": min(times),
        "goal_seconds": GOAL_SECONDS,
        "meets_goal": seconds < GOAL_SECONDS,
    }
