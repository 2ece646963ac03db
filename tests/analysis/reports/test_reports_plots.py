"""report.html's figures: fixed layout, one reused figure for the time-series panels."""

import io

import numpy as np
from PIL import Image

from rigval.analysis.reports.panels import PANELS
from rigval.analysis.reports.plots import all_pngs, time_series_png, time_series_pngs


def _pixels(png: bytes) -> np.ndarray:
    return np.asarray(Image.open(io.BytesIO(png)))


def test_reused_figure_draws_each_panel_as_a_fresh_one(fake_result):
    # reversed: the gear panel (its integer locator and shift markers) comes first and must
    # leave nothing behind on the panels drawn after it on the same figure
    r = fake_result
    together = time_series_pngs(r.aligned, r.shifts, PANELS[::-1])
    assert set(together) == {p.path for p in PANELS}
    for panel in PANELS:
        alone = _pixels(time_series_png(r.aligned, panel, r.shifts))
        assert alone.shape == (260, 1000, 4)
        np.testing.assert_array_equal(_pixels(together[panel.path]), alone)


def test_all_pngs_sizes_and_a_panel_without_data(fake_result):
    r = fake_result
    pngs = all_pngs(r.aligned.drop(columns=["rig.soc_pct", "sim.soc_pct"]), r.shifts,
                    r.operating_points)  # fmt: skip
    assert "soc" not in pngs and "speed" in pngs
    assert _pixels(pngs["operating_points"]).shape == (460, 700, 4)
