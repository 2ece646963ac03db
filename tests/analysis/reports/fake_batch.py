"""A fake analysis for batch tests: a '.mcap' file holding JSON parameters for make_result."""

import json
from pathlib import Path

from .fake_result import make_result


def fake_analyze(path: Path):
    """make_result(**params) from the file's JSON; {"broken": true} raises like a bad file.

    Each call appends the file's name to analysed.log beside it: the order they started in.
    """
    path = Path(path)
    with open(path.parent / "analysed.log", "a", encoding="utf-8") as log:
        log.write(path.name + "\n")
    params = json.loads(path.read_text())
    if params.pop("broken", False):
        raise ValueError(f"{path.name}: truncated recording")
    return make_result(**params)


def write_inputs(folder: Path, specs: dict[str, dict]) -> list[Path]:
    folder.mkdir(parents=True, exist_ok=True)
    paths = []
    for name, params in specs.items():
        p = folder / f"{name}.mcap"
        p.write_text(json.dumps(params))
        paths.append(p)
    return paths
