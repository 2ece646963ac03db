"""A fake analysis for batch tests: a '.mcap' file holding JSON parameters for make_result."""

import json
from pathlib import Path

from .fake_result import make_result


def fake_analyze(path: Path):
    """make_result(**params) from the file's JSON; {"broken": true} raises like a bad file.

    Each call appends the file's name to analysed.log beside it (the order they started in)
    and, on a Dask worker, how many batch tasks that worker is running or holds waiting.
    """
    path = Path(path)
    with open(path.parent / "analysed.log", "a", encoding="utf-8") as log:
        log.write(f"{path.name} {_batch_tasks_on_this_worker()}\n")
    params = json.loads(path.read_text())
    if params.pop("broken", False):
        raise ValueError(f"{path.name}: truncated recording")
    return make_result(**params)


def _batch_tasks_on_this_worker() -> int | None:
    try:
        from distributed import get_worker

        worker = get_worker()
    except (ImportError, ValueError):  # not running on a worker
        return None
    waiting_or_running = ("executing", "ready", "constrained", "waiting", "long-running")
    return sum(
        str(ts.key).startswith("rigval-") and ts.state in waiting_or_running
        for ts in worker.state.tasks.values()
    )


def write_inputs(folder: Path, specs: dict[str, dict]) -> list[Path]:
    folder.mkdir(parents=True, exist_ok=True)
    paths = []
    for name, params in specs.items():
        p = folder / f"{name}.mcap"
        p.write_text(json.dumps(params))
        paths.append(p)
    return paths
