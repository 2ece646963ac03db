"""A recording's decoded canonical signals as an .rrd, for `rigval view FILE.mcap`.

Rerun's own MCAP importer shows rigval's raw layer only as opaque protobuf blocks, so the
recording is decoded with its embedded DBC (rigval.analysis.pipeline.read_rig_signals) and each
canonical signal is logged column-wise on the `time` timeline, seconds from the first sample.
The session panel's Markdown escapes the file name, metadata and warnings (`escape.markdown_text`).
"""

import uuid
from pathlib import Path

import numpy as np
import rerun as rr
import rerun.blueprint as rrb

from rigval.base.signals import SIGNALS

from .escape import markdown_text

APPLICATION_ID = "rigval_recording"
TIMELINE = "time"
ENTITY_PREFIX = "signals"


def write_recording_rrd(recording: str | Path, rrd_path: str | Path) -> tuple[Path, list[str]]:
    """Decode `recording` and write its canonical signals to `rrd_path`; return the path and
    the signal names written (RigvalError for a file that is not a rigval recording)."""
    from rigval.analysis.pipeline import read_rig_signals

    warnings: list[str] = []
    series, session, info = read_rig_signals(recording, warnings)
    order = {s.name: i for i, s in enumerate(SIGNALS)}
    names = sorted(series, key=lambda n: (order.get(n, len(order)), n))
    t0 = min((float(t[0]) for t, _ in series.values() if len(t)), default=0.0)
    rrd_path = Path(rrd_path)
    rec = rr.RecordingStream(APPLICATION_ID, recording_id=str(uuid.uuid4()), send_properties=False)
    rec.save(rrd_path)
    for name in names:
        t, y = (np.asarray(a, dtype=np.float64) for a in series[name])
        rec.send_columns(
            f"{ENTITY_PREFIX}/{name}",
            indexes=[rr.TimeColumn(TIMELINE, duration=t - t0)],
            columns=rr.Scalars.columns(scalars=y),
        )
    lines = [f"# {markdown_text(Path(recording).name)}", ""]
    lines += [f"- **{markdown_text(k)}**: {markdown_text(v)}" for k, v in session.items()]
    lines += [
        "",
        f"decoded frames: {info.get('decoded_frames')}, truncated: {info.get('truncated')}",
    ]
    lines += [f"- warning: {markdown_text(w)}" for w in warnings]
    rec.log(
        "session", rr.TextDocument("\n".join(lines), media_type=rr.MediaType.MARKDOWN), static=True
    )
    views = [rrb.TimeSeriesView(origin=f"/{ENTITY_PREFIX}/{n}", name=n) for n in names]
    rec.send_blueprint(
        rrb.Blueprint(
            rrb.Horizontal(
                rrb.Grid(*views),
                rrb.TextDocumentView(origin="/session", name="Session"),
                column_shares=[4, 1],
            ),
            collapse_panels=True,
        )
    )
    rec.flush()
    rec.disconnect()
    return rrd_path, names
