"""Regenerate the replay fixtures in this directory from the virtual rig (deterministic).

    /work/venv/bin/python recordings/make_fixtures.py [--out DIR] [--only NAME]

Each fixture is `rigval rig --cycle C --schedule S --seed N --out recordings/NAME.mcap`:
the virtual rig recorded directly into MCAP (no bus, fixed start time, raw layer only), so
the same code and seed give byte-identical files. See recordings/README.md.
"""

import argparse
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
# name -> (cycle, schedule, seed)
FIXTURES = {
    "nedc-economic": ("nedc", "economic", 0),
    "udds-economic": ("udds", "economic", 0),
    "nedc-dynamic": ("nedc", "dynamic", 0),
}


def make(name: str, out_dir: Path) -> Path:
    """Write fixture `name` into out_dir; returns its path."""
    from rigval.acquisition.virtual_rig import RigConfig, build_run, record_direct

    cycle, schedule, seed = FIXTURES[name]
    run = build_run(cycle, schedule, None, RigConfig(seed=seed))
    return record_direct(out_dir / f"{name}.mcap", run, decode=False)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=HERE, help="output directory")
    parser.add_argument("--only", choices=sorted(FIXTURES), help="one fixture only")
    args = parser.parse_args(argv)
    for name in [args.only] if args.only else FIXTURES:
        path = make(name, args.out)
        sys.stderr.write(f"wrote {path} ({path.stat().st_size / 1e6:.2f} MB)\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
