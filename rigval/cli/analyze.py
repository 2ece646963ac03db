"""`rigval analyze`: one recording against the simulation -> reports (json/md/html/rrd/JUnit)."""

from rigval.cli import add_signal_map_option, add_storage_options, apply_storage_options

NAME = "analyze"
HELP = "analyse a recording against the simulation: SOC/range, alignment, metrics, shifts"
ORDER = 40


def add_cycle_options(parser) -> None:
    """`--cycle` and `--gear`, shared with `rigval batch`: what the simulation drives."""
    parser.add_argument(
        "--cycle", metavar="NAME|FILE.csv|recorded",
        help="the cycle to simulate and segment on, instead of the recording's: nedc, udds, "
        "hwfet, us06, wltc3b, a cycle CSV, or 'recorded': the measured vehicle speed, "
        "low-passed (docs/model.md, recorded cycle); default: the recording's cycle, else "
        "'recorded' when it names none but has vehicle speed")
    parser.add_argument(
        "--gear", choices=["recorded"],
        help="'recorded': the simulation engages the recorded gear (the TCU's target gear, "
        "else the gear) instead of its schedule's choice, to validate the powertrain apart "
        "from the shift schedule")


def add_arguments(parser) -> None:
    parser.add_argument("paths", nargs="+", metavar="PATH",
                        help="recording, or a directory / the files of one rotated session "
                        "(paths or URLs: s3://, gs://, az://, http(s)://; docs/remote.md)")
    parser.add_argument("--allow-gaps", action="store_true",
                        help="analyse a session with a missing segment (gap in the warnings)")
    parser.add_argument(
        "--sim",
        default="auto",
        metavar="auto|FILE.parquet|none",
        help="simulation to compare with: 'auto' runs the simulator on the cycle and schedule "
        "the recording carries (attached files) or names (default), a parquet of a simulator "
        "run, or 'none'",
    )
    parser.add_argument("--vehicle", metavar="FILE", help="vehicle TOML (default: the recording's own, else the shipped C70GB)")
    add_cycle_options(parser)
    parser.add_argument(
        "--out", metavar="DIR", help="output directory or URL prefix (default: FILE without "
        ".mcap; for a session, its first file's name without the segment number)"
    )
    parser.add_argument(
        "--criteria",
        metavar="FILE.toml",
        help="acceptance criteria (default: analysis/reports/default_criteria.toml)",
    )
    parser.add_argument("--junit", metavar="FILE.xml", help="also write the verdicts as JUnit XML")
    add_signal_map_option(parser)
    add_storage_options(parser)
    parser.add_argument("--json", action="store_true", help="print report.json to stdout")
    parser.add_argument(
        "--skip-damaged",
        action="store_true",
        help="analyse the intact rest of a recording with damaged chunks (the report's "
        "warnings list the gaps); without it a damaged recording is an error",
    )


def run(args) -> int:
    import json
    import sys

    from rigval.acquisition.session_files import session_stem
    from rigval.acquisition.signal_map import load_signal_map
    from rigval.analysis.pipeline import analyze_recording, json_safe, write_aligned
    from rigval.analysis.reports import load_criteria, report_workers, write_reports
    from rigval.analysis.session_inputs import cycle_override, inputs_line
    from rigval.base.storage import as_path, staged_dir, staged_name

    apply_storage_options(args)
    sim = None if args.sim == "none" else args.sim
    criteria = load_criteria(args.criteria)  # a bad criteria file fails before the long work
    signal_map = load_signal_map(args.signal_map)
    cycle = cycle_override(args.cycle)  # a bad --cycle fails before the long work too
    sys.stderr.write(f"analysing {' '.join(args.paths)} (sim: {args.sim}) ...\n")
    # forked now: they load the compiled analysis (to compare with a simulation) and
    # Rerun while this process reads the recording
    with report_workers(analysis=sim is not None) as workers:
        result = analyze_recording(args.paths, sim=sim, vehicle=args.vehicle,
                                   allow_gaps=args.allow_gaps, skip_damaged=args.skip_damaged,
                                   signal_map=signal_map, cycle=cycle, gear=args.gear,
                                   worker=workers and workers.analysis)
        sys.stderr.write(inputs_line(result.report) + "\n")
        recording = result.report["recording"]
        files = [as_path(p) for p in recording.get("files", [recording["path"]])]
        out = as_path(args.out) if args.out else files[0].parent / session_stem(files)
        with staged_dir(out) as local:  # a URL: written here, then put object by object
            outcome = write_reports(result, local, criteria, junit_path=args.junit,
                                    workers=workers)
            paths = [*outcome.paths.values(), write_aligned(result, local)]
    paths = [staged_name(p, local, out) for p in paths]
    for warning in result.warnings:
        sys.stderr.write(f"warning: {warning}\n")
    if args.json:
        print(json.dumps(json_safe(outcome.report), indent=2))
    else:
        r = result.report

        def fmt(key, unit, digits=2):
            value = r.get(key)
            return f"{value:.{digits}f} {unit}" if isinstance(value, float) else "n/a"

        print(
            f"SOC {fmt('soc_start_pct', '%')} -> {fmt('soc_end_pct', '%')} over {fmt('distance_km', 'km', 3)}"
        )
        print(
            f"range (SOC extrapolation) {fmt('range_km', 'km')}, energy-based {fmt('range_energy_km', 'km')}"
        )
        print(f"time offset {fmt('time_offset_s', 's', 3)}, drift {fmt('drift_ppm', 'ppm', 1)}")
        for name, m in (r.get("signals") or {}).items():
            iso = m.get("iso18571") or {}
            rating = f"ISO 18571 {iso['overall']:.3f} {iso['grade']}" if iso else "ISO n/a"
            print(f"  {name:20s} RMSE {m['rmse']:.4g}  r {m['pearson_r']:.4f}  {rating}")
        print(
            f"verdict: {outcome.verdict_text}"
            + (f" ({', '.join(outcome.failed)})" if outcome.failed else "")
        )
        for p in paths:
            print(f"wrote {p}")
    return outcome.exit_code
