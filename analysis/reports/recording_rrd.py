"""A recording's decoded canonical signals as an .rrd, for `rigval view FILE.mcap`.

Rerun's own MCAP importer shows rigval's raw layer only as opaque protobuf blocks, so the
recording is decoded with its embedded DBC (rigval.analysis.rig_signals.open_rig_session), a
time-ordered slice at a time (rigval.acquisition.session_samples.CanonicalSamples, the
analysis' own reading: the same bus per signal), and each canonical signal's native samples
are logged column-wise on the `time` timeline, seconds from the session's first sample:
memory follows one slice, not the recording.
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
    from rigval.acquisition.session_samples import CanonicalSamples
    from rigval.analysis.rig_signals import open_rig_session

    warnings: list[str] = []
    rig = open_rig_session(recording, warnings)
    session = rig.metadata
    rrd_path = Path(rrd_path)
    rec = rr.RecordingStream(APPLICATION_ID, recording_id=str(uuid.uuid4()), send_properties=False)
    rec.save(rrd_path)
    samples = CanonicalSamples(rig.files, rig.dbcs, rig.resolved)
    t0_ns, logged = None, set()
    for pieces in samples:
        if t0_ns is None and pieces:
            t0_ns = min(int(ts[0]) for _, ts, _ in pieces)
        for name, ts, y in pieces:
            rec.send_columns(
                f"{ENTITY_PREFIX}/{name}",
                indexes=[rr.TimeColumn(TIMELINE, duration=(ts - t0_ns) / 1e9)],
                columns=rr.Scalars.columns(scalars=np.asarray(y, dtype=np.float64)),
            )
            logged.add(name)
    warnings += samples.warnings()
    order = {s.name: i for i, s in enumerate(SIGNALS)}
    names = sorted(logged, key=lambda n: (order.get(n, len(order)), n))
    info = {"decoded_frames": samples.frames, "truncated": not rig.files.complete}
    warnings += [f"damaged recording: skipped {line}" for line in rig.files.damage_lines()]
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
