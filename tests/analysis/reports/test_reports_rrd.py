"""report.rrd read back: entity paths, values on the one `time` timeline, blueprint, CLI verify."""

import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from rerun.chunk import RrdReader

from rigval.analysis.reports.panels import PANELS


def _read(path):
    """{entity: {component: [(index values, column values)]}} of the recording store."""
    out: dict[str, dict[str, list]] = {}
    for chunk in RrdReader(path).stream():
        batch = chunk.to_record_batch().to_pydict()
        comps = out.setdefault(chunk.entity_path, {})
        for name, column in batch.items():
            if name.startswith("rerun.controls") or name == "time":
                continue
            comps.setdefault(name, []).append((batch.get("time"), column))
    return out


def _series(data, entity):
    """(time_s, value) of a Scalars entity."""
    ((times, values),) = data[entity]["Scalars:scalars"]
    t = np.array([d.total_seconds() for d in times])
    return t, np.array([v[0] for v in values])


@pytest.fixture(scope="module")
def rrd(written):
    result, outcome, _ = written
    return result, outcome, _read(outcome.paths["rrd"])


def test_every_panel_has_its_traces(rrd):
    result, _, data = rrd
    for panel in PANELS:
        for src in ("rig", "sim"):
            assert f"/{panel.path}/{src}" in data
    assert "/speed/target" in data
    assert {"/operating_points/efficiency_map", "/operating_points/rig/cloud", "/metrics"} <= set(
        data
    )


def test_values_and_timeline_are_the_aligned_traces(rrd):
    result, _, data = rrd
    a = result.aligned
    for entity, col in (
        ("/speed/rig", "rig.vehicle_speed_kmh"),
        ("/speed/target", "target_speed_kmh"),
        ("/motor/torque/sim", "sim.motor_torque_nm"),
        ("/soc/rig", "rig.soc_pct"),
    ):
        t, v = _series(data, entity)
        np.testing.assert_allclose(t, a["time_s"].to_numpy(), atol=1e-9)
        np.testing.assert_array_equal(v, a[col].to_numpy())
    assert t[0] == 0.0  # seconds from the test start


def test_shift_markers_sit_at_the_shift_times(rrd):
    result, _, data = rrd
    ups = result.shifts[result.shifts["kind"] == "up"]
    t, gear = _series(data, "/gear/shifts/rig_up")
    np.testing.assert_allclose(t, ups["rig_time_s"].to_numpy(), atol=1e-9)
    assert set(gear) == {2.0}  # gear after an up-shift of the two-speed box
    assert data["/gear/shifts/rig_up"]["SeriesPoints:markers"]


def test_metrics_text_and_map(rrd):
    _, outcome, data = rrd
    ((_, text),) = data["/metrics"]["TextDocument:text"]
    assert f"Verdict: **{outcome.verdict}**" in text[0][0]
    assert "vehicle_speed_kmh" in text[0][0]
    ((_, fmt),) = data["/operating_points/efficiency_map"]["Image:format"]
    assert fmt[0][0]["width"] == 40 and fmt[0][0]["height"] == 40  # the map's speed x torque bins


def test_blueprint_lays_out_every_view(written):
    _, outcome, _ = written
    reader = RrdReader(outcome.paths["rrd"])
    (bp,) = reader.blueprints()
    views = set()
    for chunk in reader.stream(store=bp):
        d = chunk.to_record_batch().to_pydict()
        if "ViewBlueprint:class_identifier" in d:
            views.add(
                (d["ViewBlueprint:class_identifier"][0][0], d["ViewBlueprint:space_origin"][0][0])
            )
    expected = {("TimeSeries", f"/{p.path}") for p in PANELS}
    expected |= {("2D", "/operating_points"), ("TextDocument", "/metrics")}
    assert views == expected


def test_rerun_cli_verifies_the_file(written):
    _, outcome, _ = written
    rerun = shutil.which("rerun") or str(Path(sys.executable).with_name("rerun"))
    if not Path(rerun).exists():
        pytest.skip("rerun CLI not installed")
    proc = subprocess.run(
        [rerun, "rrd", "verify", str(outcome.paths["rrd"])],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert proc.returncode == 0, proc.stderr
