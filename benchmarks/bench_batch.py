"""Batch validation: 2 Dask workers vs 1 on the same recordings (goal: speedup >= 1.8).

Inputs: the fixture recordings in recordings/*.mcap (each twice, so tasks split evenly)
analysed by rigval.analysis.pipeline when both exist; otherwise generated inputs (NEDC-length
synthetic analysis results, tests' fake_result) so the figure measures the batch machinery
plus real report writing.
Each cluster (rigval.analysis.batch.local_cluster, the one `rigval batch` starts) is started and
warmed (imports done, compiled code loaded) before the clock starts; `speedup` is the ratio of the best batch wall
times of alternating runs, `end_to_end_*_s` (and `end_to_end_speedup`) include starting the
cluster. `machine_2proc_speedup` (2 pure-Python processes vs 1, measured before and after)
shows how much parallelism the shared machine offered meanwhile, and `one_worker_cores_busy`
(the one worker's CPU seconds over its wall time) how much of it one worker already used: a
worker that keeps 1.2 of 2 cores busy leaves a second one at most 2 / 1.2 = 1.67x.
"""

import logging
import shutil
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
GOAL_SPEEDUP = 1.8
N_GENERATED = 6
REPEATS = 2
GENERATED_DURATION_S = 1180.0  # one NEDC


def _inputs(tmp: Path):
    """(paths, analyze function or None for the real pipeline, description, repeats)."""
    recordings = sorted((ROOT / "recordings").glob("*.mcap"))
    try:
        from rigval.analysis.pipeline import analyze_recording  # noqa: F401

        have_pipeline = True
    except ImportError:
        have_pipeline = False
    if recordings and have_pipeline:
        # every fixture twice (copies: the batch drops duplicate paths), so the tasks split
        # evenly over 2 workers whatever the number of fixtures
        (tmp / "in").mkdir()
        paths = []
        for copy in ("a", "b"):
            for rec in recordings:
                paths.append(tmp / "in" / f"{rec.stem}-{copy}.mcap")
                shutil.copyfile(rec, paths[-1])
        return paths, None, f"{len(recordings)} fixture recordings, each twice", REPEATS
    if str(ROOT) not in sys.path:
        sys.path.insert(0, str(ROOT))  # workers inherit sys.path and import the fake from tests/
    from tests.analysis.reports.fake_batch import fake_analyze, write_inputs

    specs = {f"gen{i}": {"duration_s": GENERATED_DURATION_S, "seed": i} for i in range(N_GENERATED)}
    paths = write_inputs(tmp / "in", specs)
    return paths, fake_analyze, f"{N_GENERATED} generated NEDC-length results", REPEATS


def _warm(dask_worker=None) -> None:
    """A worker's start-up, before the clock: the batch module its tasks run from (their
    first unpickling imports it, ~2 s) and the report modules imported, the compiled code
    (numba's set-up and cache) loaded."""
    import rerun  # noqa: F401

    import rigval.analysis.batch  # noqa: F401
    import rigval.analysis.pipeline  # noqa: F401
    import rigval.analysis.reports.html_report  # noqa: F401
    import rigval.analysis.reports.plots  # noqa: F401
    import rigval.analysis.reports.rrd_report  # noqa: F401
    from rigval.analysis.compiled import load_compiled

    load_compiled()


def _cpu_s(dask_worker=None) -> float:
    """CPU seconds of this worker process so far, all its threads."""
    import resource

    usage = resource.getrusage(resource.RUSAGE_SELF)
    return usage.ru_utime + usage.ru_stime


def machine_speedup(n: int = 8_000_000) -> float:
    """What 2 processes gain over 1 on pure-Python work right now: the parallelism the shared
    machine actually offers, the ceiling for `speedup`."""
    import subprocess

    cmd = [sys.executable, "-c", f"s = 0\nfor i in range({n}): s += i * i"]
    t0 = time.perf_counter()
    for _ in range(2):
        subprocess.run(cmd, check=True)
    serial = time.perf_counter() - t0
    t0 = time.perf_counter()
    procs = [subprocess.Popen(cmd) for _ in range(2)]
    for p in procs:
        p.wait()
    return serial / (time.perf_counter() - t0)


def _timed_batch(paths, analyze, out: Path, workers: int) -> tuple[float, float, float]:
    """(batch wall time on a warm cluster, end-to-end time including cluster start, CPU
    seconds the workers spent in the batch)."""
    from distributed import Client

    from rigval.analysis.batch import local_cluster, run_batch

    t0 = time.perf_counter()
    with local_cluster(workers) as cluster, Client(cluster) as client:
        client.run(_warm)
        cpu0 = sum(client.run(_cpu_s).values())
        t1 = time.perf_counter()
        outcome = run_batch(
            paths, out, scheduler=cluster.scheduler_address, analyze=analyze, progress=False
        )
        t2 = time.perf_counter()
        cpu = sum(client.run(_cpu_s).values()) - cpu0
    errors = [s.row for s in outcome.sessions if s.row["status"] == "ERROR"]
    if errors:
        raise RuntimeError(f"batch benchmark: {errors[0]['session']}: {errors[0]['error']}")
    return t2 - t1, t2 - t0, cpu


def run() -> dict:
    # a worker slow to exit on a busy machine is killed on close: expected, not worth a warning
    logging.getLogger("distributed.nanny").setLevel(logging.ERROR)
    tmp = Path(tempfile.mkdtemp(prefix="rigval-bench-batch-"))
    try:
        paths, analyze, what, repeats = _inputs(tmp)
        ceiling = [machine_speedup()]
        # alternate 1, 2, 1, 2 workers and keep each best: the machine is shared and noisy
        runs = {1: [], 2: []}
        for i in range(repeats):
            for workers in (1, 2):
                runs[workers].append(
                    _timed_batch(paths, analyze, tmp / f"out{workers}-{i}", workers)
                )
        ceiling.append(machine_speedup())
        one, one_e2e, one_cpu = min(runs[1])
        two, two_e2e, _ = min(runs[2])
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    speedup = one / two
    return {
        "inputs": what,
        "sessions": len(paths),
        "one_worker_s": round(one, 2),
        "two_workers_s": round(two, 2),
        "speedup": round(speedup, 2),
        "machine_2proc_speedup": round(sum(ceiling) / len(ceiling), 2),
        # a session's work runs partly in threads (the read-ahead, Rerun's encoder): the
        # cores one worker already keeps busy lower what a second worker can add
        "one_worker_cores_busy": round(one_cpu / one, 2),
        "end_to_end_one_worker_s": round(one_e2e, 2),
        "end_to_end_two_workers_s": round(two_e2e, 2),
        "end_to_end_speedup": round(one_e2e / two_e2e, 2),
        "goal": f"speedup >= {GOAL_SPEEDUP}",
        "meets_goal": speedup >= GOAL_SPEEDUP,
    }
