"""Regenerate the replay fixtures in this directory from the virtual rig (deterministic).

    /work/venv/bin/python recordings/make_fixtures.py [--out DIR] [--only NAME]

Each fixture is `rigval rig --cycle C --schedule S --seed N --out recordings/NAME.mcap`:
the virtual rig recorded directly into MCAP (no bus, fixed start time, raw layer only), so
the same code and seed give byte-identical files. A session fixture is a directory of
rotated segments on two buses: `rigval rig ... --duration D --two-buses --rotate-s R
--out recordings/NAME/`. See recordings/README.md.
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
# name -> (cycle, schedule, seed, rig seconds, segment seconds): NEDC's first 3 x ECE-15
SESSIONS = {"ece3-pt-dyno": ("nedc", "economic", 0, 590.0, 150.0)}


def session_run(name: str):
    """The virtual-rig run of session fixture `name` (two buses: pt and dyno)."""
    from rigval.acquisition.virtual_rig import TWO_BUSES, RigConfig, build_run

    cycle, schedule, seed, duration_s, _ = SESSIONS[name]
    config = RigConfig(seed=seed, message_buses=dict(TWO_BUSES))
    return build_run(cycle, schedule, None, config, duration_s=duration_s)


def make(name: str, out_dir: Path) -> Path:
    """Write fixture `name` into out_dir; returns its path (a session's: its directory)."""
    from rigval.acquisition.virtual_rig import RigConfig, build_run, record_direct, record_rotated

    if name in SESSIONS:
        files = record_rotated(out_dir / name, session_run(name), SESSIONS[name][4],
                               decode=False)
        return files[0].parent
    cycle, schedule, seed = FIXTURES[name]
    run = build_run(cycle, schedule, None, RigConfig(seed=seed))
    return record_direct(out_dir / f"{name}.mcap", run, decode=False)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=HERE, help="output directory")
    parser.add_argument("--only", choices=sorted([*FIXTURES, *SESSIONS]),
                        help="one fixture only")
    args = parser.parse_args(argv)
    for name in [args.only] if args.only else [*FIXTURES, *SESSIONS]:
        path = make(name, args.out)
        size = sum(f.stat().st_size for f in path.glob("*.mcap")) if path.is_dir() else (
            path.stat().st_size)
        sys.stderr.write(f"wrote {path} ({size / 1e6:.2f} MB)\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
