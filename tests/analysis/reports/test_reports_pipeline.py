"""write_reports on a real AnalysisResult: the simulator's NEDC as the simulation, a perturbed
copy of it as the rig, through rigval.analysis.pipeline.analyze_frames."""

import json

import numpy as np
import pytest
from rerun.chunk import RrdReader

pipeline = pytest.importorskip("rigval.analysis.pipeline")
simulate = pytest.importorskip("rigval.sims.simulate")


@pytest.mark.slow
def test_reports_from_the_real_pipeline(tmp_path):
    from rigval.analysis.reports import write_reports

    sim = simulate.simulate(None, "NEDC", "general", output_dt_s=0.1).frame
    rig = sim.copy()
    rig["vehicle_speed_kmh"] += np.random.default_rng(0).normal(0, 0.3, len(rig))
    from rigval.sims.vehicle import load_vehicle

    result = pipeline.analyze_frames(
        rig, sim, metadata={"cycle": "NEDC", "schedule": "general"}, vehicle=load_vehicle()
    )
    outcome = write_reports(
        result, tmp_path, formats=("json", "md", "rrd"), junit_path=tmp_path / "j.xml"
    )
    report = json.loads((tmp_path / "report.json").read_text())
    # the rig is the simulation: its extrapolated range matches the simulator's (paper Table 3 formula)
    assert abs(report["range_vs_sim"]["difference_pct"]) < 0.5
    by_name = {c["name"]: c["status"] for c in report["criteria"]}
    assert by_name["grade_vehicle_speed"] == "PASS" and by_name["range_vs_simulation"] == "PASS"
    assert by_name["speed_rmsse"] == (
        "FAIL" if report["j2951"].get("rmsse_kmh") is None else "PASS"
    )
    speed = {}
    for chunk in RrdReader(outcome.paths["rrd"]).stream():
        if chunk.entity_path == "/speed/rig" and not chunk.is_static:
            speed = chunk.to_record_batch().to_pydict()
    values = np.array([v[0] for v in speed["Scalars:scalars"]])
    expected = result.aligned["rig.vehicle_speed_kmh"].to_numpy()
    np.testing.assert_array_equal(values, expected[np.isfinite(expected)])
