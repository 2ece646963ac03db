"""A real campaign end to end: `rigval campaign` records 2 cycles x 3 schedules x 2 seeds on
the virtual rig, `rigval batch` analyses them, then one more session is added and re-run."""

import contextlib
import io
import json

import pandas as pd
import pytest

from rigval.acquisition.virtual_rig.campaign import (
    NOISE_SCALE_BOUNDS,
    SOC0_PCT_BOUNDS,
    seeded_config,
)
from rigval.acquisition.virtual_rig.config import DEFAULT_NOISE, RigConfig
from rigval.cli.main import main


@pytest.fixture(scope="module")
def campaign(tmp_path_factory):
    """(recordings folder, batch folder, each command's last line): 12 sessions recorded and
    analysed, then a 13th recorded and the batch run again (one worker: one session to do).
    Built once per run: its tests are one xdist group (tests/conftest.py)."""
    root = tmp_path_factory.mktemp("campaign")
    rec, out = root / "rec", root / "out"
    lines = []
    for argv in (
        ["campaign", "--out", str(rec), "--seeds", "2", "--quiet"],
        ["batch", str(rec), "--out", str(out), "--workers", "2", "--quiet"],
        ["campaign", "--out", str(rec), "--cycles", "nedc", "--schedules", "economic",
         "--first-seed", "2", "--seeds", "1", "--quiet"],
        ["batch", str(rec), "--out", str(out), "--workers", "1", "--quiet"],
    ):  # fmt: skip
        buf = io.StringIO()
        with contextlib.redirect_stdout(buf):
            code = main(argv)
        assert code in (0, 1), (argv, code)
        lines.append(buf.getvalue().strip().splitlines()[-1])
    return rec, out, lines


@pytest.mark.slow
def test_campaign_sessions_and_their_variation(campaign):
    rec, _, lines = campaign
    assert lines[0].startswith("12 sessions in ")
    names = sorted(p.name for p in rec.glob("*.mcap"))
    assert len(names) == 13 and "nedc-economic-seed2.mcap" in names
    assert "udds-general-seed1.mcap" in names


def test_seeded_config_varies_within_bounds():
    configs = [seeded_config(seed) for seed in range(20)]
    assert seeded_config(7) == configs[7]  # deterministic
    for c in configs:
        scale = c.noise["motor_speed_rpm"] / DEFAULT_NOISE["motor_speed_rpm"]
        assert NOISE_SCALE_BOUNDS[0] <= scale <= NOISE_SCALE_BOUNDS[1]
        assert c.noise["dc_current_a"] / DEFAULT_NOISE["dc_current_a"] == pytest.approx(scale)
        assert c.ambient_temp_c == RigConfig().ambient_temp_c  # a design factor, not a draw
        assert SOC0_PCT_BOUNDS[0] <= c.soc0_pct <= SOC0_PCT_BOUNDS[1]
        c.check()
    assert len({c.soc0_pct for c in configs}) == 20
    # everything else is the rig's default
    assert configs[3].clock_drift_ppm == RigConfig().clock_drift_ppm and configs[3].seed == 3


@pytest.mark.slow
def test_economic_beats_dynamic_on_the_rig_and_in_the_simulation(campaign):
    _, out, lines = campaign
    assert lines[1].endswith("; analysed 12, reused 0")
    summary = json.loads((out / "summary.json").read_text())
    assert summary["status"]["ERROR"] == 0
    table = pd.DataFrame(summary["comparison_table"]).set_index(["cycle", "schedule", "baseline"])
    comparisons = {(c["cycle"], c["schedule"], c["baseline"]): c for c in summary["comparisons"]}
    for cycle in ("nedc", "udds"):  # the metadata names the built-in cycles as given
        row = table.loc[(cycle, "economic", "dynamic")]
        entry = comparisons[(cycle, "economic", "dynamic")]
        assert entry["rig_gain_pct"] == row["rig_gain_pct"] and entry["p_value"] == row["rig_p_value"]
        assert entry["rig_gain_ci95"] == [row["rig_gain_ci_low_pct"], row["rig_gain_ci_high_pct"]]
        assert (cycle, "economic", "general") in comparisons  # the paper's second baseline
        assert row["rig_gain_pct"] > 0 and row["sim_gain_pct"] > 0, (cycle, row.to_dict())
        assert row["rig_n"] == (3 if cycle == "nedc" else 2) and row["sim_n"] == row["rig_n"]
        assert row["sim_gain_ci_low_pct"] < row["sim_gain_pct"] < row["sim_gain_ci_high_pct"]
        assert row["paper_gain_pct"] == pytest.approx({"nedc": 6.22, "udds": 4.63}[cycle], abs=0.01)
    page = (out / "summary.html").read_text()
    assert 'id="comparison"' in page and '<figure id="plot-ranges"' in page and "<svg " in page


@pytest.mark.slow
def test_adding_a_session_analyses_only_it(campaign):
    _, out, lines = campaign
    assert lines[3].endswith("; analysed 1, reused 12")
    summary = json.loads((out / "summary.json").read_text())
    assert (summary["sessions"], summary["analysed"], summary["reused"]) == (13, 1, 12)
    assert summary["status"]["ERROR"] == 0


def test_campaign_bad_arguments_are_user_errors(tmp_path, capsys):
    assert main(["campaign", "--out", str(tmp_path), "--seeds", "0"]) == 2
    assert "--seeds must be >= 1, got 0" in capsys.readouterr().err
    assert main(["campaign", "--out", str(tmp_path), "--cycles", " ,"]) == 2
    assert "--cycles needs at least one value" in capsys.readouterr().err
    assert main(["campaign", "--out", str(tmp_path), "--cycles", "mars", "--seeds", "1"]) == 2
    assert "unknown cycle 'mars'" in capsys.readouterr().err
    assert list(tmp_path.glob("*.mcap")) == []
