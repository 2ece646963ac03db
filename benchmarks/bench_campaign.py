"""A campaign: `rigval batch` on 36 virtual-rig sessions (NEDC, UDDS x dynamic, economic,
general x 6 seeds) with 2 workers, then again with nothing new, then with one session added.

Figures: `sessions_per_min` of the first run (end to end: cluster start, analyses, summary);
`rerun_s`, the second, incremental run with nothing new, and `rerun_pct` of the first (goal
<= 5 %: it fingerprints the recordings, reads the catalogue and writes the summary, and
starts no cluster); `add_one_s`, recording nothing and analysing the one new session (the
cluster start included). Generating the recordings (`generate_s`) is not part of the batch.
"""

import logging
import shutil
import tempfile
import time
from pathlib import Path

CYCLES = ("nedc", "udds")
SCHEDULES = ("dynamic", "economic", "general")
SEEDS = 6
WORKERS = 2
GOAL_RERUN_PCT = 5.0


def _batch(rec: Path, out: Path):
    from rigval.analysis.batch import run_batch

    t0 = time.perf_counter()
    outcome = run_batch([rec], out, workers=WORKERS, progress=False)
    elapsed = time.perf_counter() - t0
    errors = [s.row for s in outcome.sessions if s.row["status"] == "ERROR"]
    if errors:
        raise RuntimeError(f"campaign benchmark: {errors[0]['session']}: {errors[0]['error']}")
    return elapsed, outcome


def run() -> dict:
    from rigval.acquisition.virtual_rig.campaign import record_campaign

    logging.getLogger("distributed.nanny").setLevel(logging.ERROR)
    tmp = Path(tempfile.mkdtemp(prefix="rigval-bench-campaign-"))
    try:
        rec, out = tmp / "rec", tmp / "out"
        t0 = time.perf_counter()
        paths = record_campaign(rec, CYCLES, SCHEDULES, range(SEEDS))
        generate_s = time.perf_counter() - t0
        first_s, first = _batch(rec, out)
        rerun_s, rerun = _batch(rec, out)
        record_campaign(rec, CYCLES[:1], SCHEDULES[1:2], [SEEDS])
        add_s, added = _batch(rec, out)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    rerun_pct = 100.0 * rerun_s / first_s
    return {
        "sessions": len(paths),
        "workers": WORKERS,
        "generate_s": round(generate_s, 1),
        "first_run_s": round(first_s, 1),
        "sessions_per_min": round(60.0 * len(paths) / first_s, 1),
        "rerun_s": round(rerun_s, 2),
        "rerun_pct": round(rerun_pct, 2),
        "rerun_analysed_reused": (rerun.analysed, rerun.reused),
        "add_one_s": round(add_s, 1),
        "add_one_analysed_reused": (added.analysed, added.reused),
        "goal": f"rerun <= {GOAL_RERUN_PCT} % of the first run",
        "meets_goal": rerun_pct <= GOAL_RERUN_PCT and rerun.analysed == 0,
    }
