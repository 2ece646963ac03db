"""Run rigval's benchmarks: `python benchmarks/run.py [NAME ...] [--json]`.

Each `benchmarks/bench_NAME.py` defines `run() -> dict` returning its figures (and, where
the issue sets a goal, `goal` and `meets_goal`). Timings are noisy on a shared machine:
benchmarks compare ratios measured side by side in one run; tests never assert on time.
"""

import argparse
import importlib.util
import json
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent


def available() -> dict[str, Path]:
    """Benchmark name -> file, for every bench_*.py beside this script."""
    return {p.stem.removeprefix("bench_"): p for p in sorted(HERE.glob("bench_*.py"))}


def load(path: Path):
    spec = importlib.util.spec_from_file_location(path.stem, path)
    module = importlib.util.module_from_spec(spec)
    sys.path.insert(0, str(HERE))
    spec.loader.exec_module(module)
    return module


def main(argv: list[str] | None = None) -> int:
    benches = available()
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("names", nargs="*", metavar="NAME", help=f"any of: {', '.join(benches)}")
    parser.add_argument("--json", action="store_true", help="print one JSON object keyed by name")
    args = parser.parse_args(argv)
    unknown = [n for n in args.names if n not in benches]
    if unknown:
        parser.error(f"unknown benchmark {unknown[0]!r}; choose from {', '.join(benches)}")
    results = {}
    for name in args.names or list(benches):
        if not args.json:
            print(f"== {name}", flush=True)
        results[name] = load(benches[name]).run()
        if not args.json:
            for key, value in results[name].items():
                print(f"   {key}: {value}")
    if args.json:
        print(json.dumps(results, indent=2))
    return 0


if __name__ == "__main__":
    sys.exit(main())
