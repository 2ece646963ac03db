"""`rigval paper` end to end: every experiment of the reproduction (goal: well under 60 s).

Times `rigval.sims.paper.run_paper` (schedules, three 0-100 km/h runs, six depletion ranges, two
traces, the braking-schedule runs) after one warm-up run that compiles the numba loop.
"""

import time

GOAL_S = 60.0
REPEATS = 3


def run() -> dict:
    from rigval.sims.paper import run_paper

    run_paper()  # warm-up: numba compile / cache load
    times = []
    for _ in range(REPEATS):
        t0 = time.perf_counter()
        res = run_paper().result
        times.append(time.perf_counter() - t0)
    best = min(times)
    return {"rigval_paper_best_s": round(best, 2), "rigval_paper_runs_s": [round(t, 2) for t in times],
            "all_targets_met": res["all_targets_met"], "goal": f"< {GOAL_S:g} s",
            "meets_goal": best < GOAL_S}
