"""The batch's catalogue (incremental re-runs) and campaign summary files, with the fake
analysis on a real one-worker Dask cluster."""

import hashlib
import json
import xml.etree.ElementTree as ET
from dataclasses import replace

import numpy as np
import pandas as pd
import pytest
from rerun.chunk import RrdReader

from rigval.analysis.batch import run_batch
from rigval.analysis.campaign_catalog import (
    CATALOG_FILE,
    criteria_hash,
    fingerprint,
    load_catalog,
    reusable,
    session_keys,
    write_catalog,
)
from rigval.analysis.campaign_stats import analyse_campaign
from rigval.analysis.reports.campaign_plots import campaign_figures, gains_svg, ranges_svg
from rigval.analysis.reports.campaign_tables import group_label
from rigval.analysis.reports.criteria import parse_criteria
from rigval.base.errors import RigvalError

from .fake_batch import fake_analyze, write_inputs
from .hostile import HOSTILE
from .svg_read import axis_map, find, move_points, parse
from .test_reports_batch import CRITERIA


def _campaign():
    """Three schedules (one named by hostile text) of four sessions each, by hand."""
    rows, meta = [], []
    rng = np.random.default_rng(0)
    for schedule, base in (("dynamic", 100.0), ("economic", 106.0), (HOSTILE[0], 95.0)):
        for i in range(4):
            rows.append({"session": f"{schedule}-{i}", "status": "PASS", "cycle": "UDDS",
                         "schedule": schedule, "range_km": base + rng.normal(0, 2),
                         "sim_range_km": base + 1 + rng.normal(0, 1)})
            meta.append({"start_time": f"2026-01-0{i + 1}T10:00:00Z"})
    return analyse_campaign(pd.DataFrame(rows), meta, ["cycle", "schedule"])


def _bars(root, label) -> np.ndarray:
    """(n, 3) x, low, high pixels of each error bar of the series `label`."""
    (path,) = find(root, "path", "errorbars", data_label=label)
    first = path.get("d").split("M")[1:][::3]  # a bar "x,lowVhigh", then its two caps
    return np.array([[float(v) for v in c.replace("V", ",").split(",")] for c in first])


def test_campaign_error_bars_span_each_groups_95_ci():
    campaign = _campaign()
    root = parse(ranges_svg(campaign))
    fy = axis_map(root, "y")
    (xt,) = find(root, "g", "x-ticks")
    labels = [t.text for t in xt if t.text]
    assert labels == sorted(group_label(k) for k in [("UDDS", "dynamic"), ("UDDS", "economic"),
                                                     ("UDDS", HOSTILE[0])])  # escaped, shown
    for side in ("rig", "sim"):
        g = campaign.groups[campaign.groups["kpi"] == f"{side}_range_km"]
        g = g.assign(label=[group_label(v) for v in g[campaign.by].itertuples(index=False)])
        g = g.sort_values("label")
        bars = _bars(root, f"{side} (mean, 95 % CI)")
        np.testing.assert_allclose(fy(bars[:, 1]), g["ci_low"], atol=0.02)
        np.testing.assert_allclose(fy(bars[:, 2]), g["ci_high"], atol=0.02)
        (dots,) = find(root, "path", "markers", data_label=f"{side} (mean, 95 % CI)")
        np.testing.assert_allclose(fy(move_points(dots.get("d"))[:, 1]), g["mean"], atol=0.02)
    rig, sim = _bars(root, "rig (mean, 95 % CI)"), _bars(root, "sim (mean, 95 % CI)")
    assert np.all(rig[:, 0] < sim[:, 0])  # side by side, not on top of each other


def test_campaign_gains_and_every_figure_present():
    campaign = _campaign()
    root = parse(gains_svg(campaign))
    fy = axis_map(root, "y")
    c = campaign.comparison
    bars = _bars(root, "rig (95 % CI)")
    np.testing.assert_allclose(fy(bars[:, 1]), c["rig_gain_ci_low_pct"], atol=0.02)
    np.testing.assert_allclose(fy(bars[:, 2]), c["rig_gain_ci_high_pct"], atol=0.02)
    (zero,) = find(root, "path", "hline")
    assert abs(fy(float(zero.get("d").split(",")[1].split("H")[0]))) < 0.05
    assert set(campaign_figures(campaign)) == {"ranges", "gains", "trend-rig-range"}


def _analysed(folder) -> list[str]:
    log = folder / "analysed.log"
    return [line.split()[0] for line in log.read_text().splitlines()] if log.exists() else []


def _batch(inputs, out, scheduler=None, **kwargs):
    """run_batch of the fake analysis, on the shared cluster at `scheduler` (or a local one)."""
    return run_batch(inputs, out, workers=1, scheduler=scheduler, criteria=CRITERIA,
                     analyze=fake_analyze, progress=False, **kwargs)  # fmt: skip


@pytest.mark.slow
def test_rerun_reuses_unchanged_sessions_and_analyses_new_ones(tmp_path, dask_scheduler):
    folder = tmp_path / "in"
    write_inputs(folder, {f"s{i}": {"duration_s": 60.0, "seed": i} for i in range(3)})
    write_inputs(folder, {"bad": {"duration_s": 60.0, "rmsse_kmh": 1.7}})
    out = tmp_path / "out"
    first = _batch([folder], out, dask_scheduler)
    assert (first.analysed, first.reused) == (4, 0)
    catalog = load_catalog(out)
    assert list(catalog["session"]) == ["bad", "s0", "s1", "s2"]
    assert catalog.loc[1, "fingerprint"] == (
        "sha256:" + hashlib.sha256((folder / "s0.mcap").read_bytes()).hexdigest()
    )
    assert json.loads(catalog.loc[1, "metadata_json"])["cycle"] == "NEDC"
    assert sorted(_analysed(folder)) == ["bad.mcap", "s0.mcap", "s1.mcap", "s2.mcap"]

    # nothing new: no analysis at all, the same rows, verdicts and JUnit file
    (folder / "analysed.log").unlink()
    again = _batch([folder], out, dask_scheduler, junit_path=out / "junit.xml")
    assert (again.analysed, again.reused) == (0, 4)
    assert _analysed(folder) == []
    assert [s.row["status"] for s in again.sessions] == ["FAIL", "PASS", "PASS", "PASS"]
    assert [s.row["range_km"] for s in again.sessions] == [
        s.row["range_km"] for s in first.sessions
    ]
    assert again.exit_code == 1
    root = ET.parse(out / "junit.xml").getroot()
    assert root.get("tests") == "8" and root.get("failures") == "1"
    summary = json.loads((out / "summary.json").read_text())
    assert (summary["analysed"], summary["reused"], summary["sessions"]) == (0, 4, 4)

    # one new session and one edited: exactly those two are analysed
    write_inputs(folder, {"s3": {"duration_s": 60.0, "seed": 3}})
    write_inputs(folder, {"s1": {"duration_s": 60.0, "seed": 11}})
    third = _batch([folder], out, dask_scheduler)
    assert sorted(_analysed(folder)) == ["s1.mcap", "s3.mcap"]
    assert (third.analysed, third.reused) == (2, 3)
    assert {s.row["session"] for s in third.sessions if not s.reused} == {"s1", "s3"}
    assert len(load_catalog(out)) == 5

    # other criteria, or --force: everything again
    (folder / "analysed.log").unlink()
    other = parse_criteria({"criterion": [{"name": "rmsse", "metric": "j2951.rmsse_kmh", "max": 2}]})
    relaxed = run_batch([folder], out, scheduler=dask_scheduler, criteria=other,
                        analyze=fake_analyze, progress=False)  # fmt: skip
    assert relaxed.analysed == 5 and relaxed.exit_code == 0
    (folder / "analysed.log").unlink()
    forced = run_batch([folder], out, scheduler=dask_scheduler, criteria=other,
                       analyze=fake_analyze, progress=False, force=True)  # fmt: skip
    assert (forced.analysed, forced.reused) == (5, 0) and len(_analysed(folder)) == 5


def test_a_damaged_catalogue_is_a_user_error(tmp_path):
    inputs = write_inputs(tmp_path / "in", {"s0": {}})
    (tmp_path / "out").mkdir()
    (tmp_path / "out" / CATALOG_FILE).write_bytes(b"not parquet")
    with pytest.raises(RigvalError, match="cannot read the catalogue .*use --force"):
        _batch(inputs, tmp_path / "out")


def test_fingerprint_is_the_content(tmp_path):
    a, b = tmp_path / "a.mcap", tmp_path / "b.mcap"
    a.write_bytes(b"same bytes")
    b.write_bytes(b"same bytes")
    assert fingerprint(a) == fingerprint(b) == "sha256:" + hashlib.sha256(b"same bytes").hexdigest()
    b.write_bytes(b"same byteS")
    assert fingerprint(a) != fingerprint(b)


@pytest.mark.slow
def test_summary_files_of_a_fake_campaign(tmp_path, dask_scheduler):
    specs = {}
    for schedule, rmsse in (("dynamic", 0.5), ("economic", 0.6)):
        for seed in range(3):
            specs[f"{schedule}-{seed}"] = {"duration_s": 60.0, "seed": seed, "rmsse_kmh": rmsse}
    inputs = write_inputs(tmp_path / "in", specs)
    out = tmp_path / "out"
    outcome = _batch(inputs, out, dask_scheduler, group_by=["cycle", "rmsse_kmh"])
    assert outcome.analysed == 6
    summary = json.loads((out / "summary.json").read_text())
    assert summary["group_by"] == ["cycle", "rmsse_kmh"]
    groups = pd.DataFrame(summary["group_table"])
    rig = groups[groups["kpi"] == "rig_range_km"]
    assert sorted(rig["rmsse_kmh"]) == ["0.5", "0.6"] and list(rig["n"]) == [3, 3]
    csv = pd.read_csv(out / "summary.csv")
    expected = csv[csv["rmsse_kmh"] == 0.5]["range_km"].mean()
    assert rig[rig["rmsse_kmh"] == "0.5"]["mean"].iloc[0] == pytest.approx(expected)
    entry = next(g for g in summary["groups"] if g["key"] == {"cycle": "NEDC", "rmsse_kmh": "0.5"})
    assert entry["n"] == 3 and entry["range_km"]["mean"] == pytest.approx(expected)
    assert entry["range_km"]["ci95_low"] <= expected <= entry["range_km"]["ci95_high"]
    assert set(entry["wh_per_km"]) == {"mean", "std", "ci95_low", "ci95_high", "n"}
    assert summary["comparisons"] == []  # no schedule among the keys: nothing to compare
    md = (out / "summary.md").read_text()
    assert "## Groups by cycle, rmsse_kmh" in md and "| NEDC | 0.5 | rig range (km) | 3 |" in md
    page = (out / "summary.html").read_text()
    assert 'id="groups"' in page and page.count("<svg ") == page.count("<figure ") >= 3
    entities = {c.entity_path for c in RrdReader(out / "summary.rrd").stream()}
    assert {"/kpis/rig_range_km/group0", "/kpis/rig_range_km/group1", "/summary"} <= entities


def test_reuse_needs_the_same_key_a_report_and_no_error(tmp_path):
    rec = tmp_path / "run.mcap"
    rec.write_bytes(b"recording")
    (tmp_path / "run").mkdir()
    (tmp_path / "run" / "report.json").write_text('{"verdict": "PASS"}')
    (key,) = session_keys([rec], ["run"], "1.0", criteria_hash(CRITERIA, "analyze"))
    row = {"session": "run", "status": "PASS", "range_km": 120.5, "report_dir": "run"}
    write_catalog([row], [{"cycle": "NEDC"}], [key], tmp_path)
    found = reusable(load_catalog(tmp_path), [key], tmp_path)
    assert found["run"].row == row and found["run"].metadata == {"cycle": "NEDC"}
    assert found["run"].report == {"verdict": "PASS"}
    for changed in (
        replace(key, fingerprint="sha256:0"),
        replace(key, rigval_version="1.1"),
        replace(key, criteria_hash=criteria_hash(CRITERIA[:1], "analyze")),
        replace(key, session="run-2"),
    ):
        assert reusable(load_catalog(tmp_path), [changed], tmp_path) == {}
    assert reusable(load_catalog(tmp_path).drop(columns="recording_abs"), [key], tmp_path) == {}
    write_catalog([{**row, "status": "ERROR"}], [{}], [key], tmp_path)
    assert reusable(load_catalog(tmp_path), [key], tmp_path) == {}
    write_catalog([row], [{}], [key], tmp_path)
    (tmp_path / "run" / "report.json").unlink()
    assert reusable(load_catalog(tmp_path), [key], tmp_path) == {}
