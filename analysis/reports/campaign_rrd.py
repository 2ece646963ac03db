"""summary.rrd: every session's figures on a `session` timeline, one line per group, with the
campaign summary (summary.md) as a text panel; the blueprint puts one plot per figure on the
left and the text on the right."""

import uuid
from pathlib import Path

import numpy as np
import rerun as rr
import rerun.blueprint as rrb

from rigval.analysis.campaign_stats import KPIS, Campaign

from .campaign_tables import KPI_TITLES, group_label
from .escape import plain_text
from .rrd_report import send_series

APPLICATION_ID = "rigval_campaign"
TIMELINE = "session"  # the sessions in start-time order, 0, 1, 2, ...
SUMMARY_ENTITY = "summary"
# Line colours of the groups, in turn (matplotlib's tab10).
_PALETTE = [(31, 119, 180), (255, 127, 14), (44, 160, 44), (214, 39, 40), (148, 103, 189),
            (140, 86, 75), (227, 119, 194), (127, 127, 127), (188, 189, 34), (23, 190, 207)]  # fmt: skip


def write_campaign_rrd(path: str | Path, campaign: Campaign, summary_markdown: str) -> Path:
    """Write summary.rrd at `path`; `summary_markdown` is already escaped (summary.md)."""
    path = Path(path)
    rec = rr.RecordingStream(APPLICATION_ID, recording_id=str(uuid.uuid4()), send_properties=False)
    rec.save(path)
    sessions = campaign.sessions
    index = np.arange(len(sessions))
    groups = sessions.groupby(campaign.by, dropna=False, sort=True).indices
    for g, (key, rows) in enumerate(groups.items()):
        key = key if isinstance(key, tuple) else (key,)
        name = plain_text(group_label(key))
        for kpi in KPIS:
            values = sessions[kpi].to_numpy(dtype=np.float64)[rows]
            color = _PALETTE[g % len(_PALETTE)]
            send_series(rec, f"kpis/{kpi}/group{g}", index[rows], values, name, color, TIMELINE)
    rec.log(
        SUMMARY_ENTITY,
        rr.TextDocument(summary_markdown, media_type=rr.MediaType.MARKDOWN),
        static=True,
    )
    rec.send_blueprint(blueprint())
    rec.flush()
    rec.disconnect()
    return path


def blueprint() -> rrb.Blueprint:
    """Left: one plot per figure (a line per group over the sessions); right: the summary."""
    plots = [rrb.TimeSeriesView(origin=f"/kpis/{kpi}", name=KPI_TITLES[kpi]) for kpi in KPIS]
    return rrb.Blueprint(
        rrb.Horizontal(
            rrb.Vertical(*plots),
            rrb.TextDocumentView(origin=f"/{SUMMARY_ENTITY}", name="Campaign summary"),
            column_shares=[3, 2],
        ),
        collapse_panels=True,
    )
