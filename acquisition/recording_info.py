"""Summary of a recording for `rigval info`: buses, frames per bus and ID, duration, bus
load, decoded channels, metadata, attachments, lost frames, frames that do not fit their DBC
message, reception gaps and damaged chunks (the rest of a damaged recording is still
summarised)."""

import hashlib
from pathlib import Path

import numpy as np

from rigval.acquisition.bus_load import recorded_bus_load
from rigval.acquisition.raw_frames import FLAG_ERROR, FLAG_EXTENDED
from rigval.acquisition.recording_format import (
    BUS_METADATA_PREFIX,
    BUS_STATS_PREFIX,
    SESSION_METADATA,
    attachment_kind,
    describe_undecodable,
    undecodable_counts,
)
from rigval.acquisition.recording_damage import damage_lines, damage_summary
from rigval.acquisition.recording_reader import (
    frames_from_blocks,
    iter_chunks,
    read_blocks,
    scan,
)

SHA256_PREFIX = 12  # hex digits of an attachment's SHA-256 shown (enough to tell files apart)
GAP_MIN_S = 0.5  # a pause longer than this (and 10x the bus's median interval) is a gap


def summarize(path: str | Path, max_gaps: int = 10) -> dict:
    """A JSON-ready description of the recording at `path`; every chunk is checked and the
    damaged ones are listed (`damaged_chunks`), the rest summarised."""
    index = scan(path, skip_damaged=True)
    raw = index.raw_channels()
    counts = index.message_counts()
    metadata = {m.name: dict(m.metadata) for m in index.metadata}
    stored_stats = {k.removeprefix(BUS_STATS_PREFIX): v for k, v in metadata.items()
                    if k.startswith(BUS_STATS_PREFIX)}
    blocks = read_blocks(path, None, index)
    for _ in iter_chunks(index, set(index.channels) - set(raw)):
        pass  # the decoded layer's chunks: read to check them
    buses = {}
    t0 = t1 = None
    for name in dict.fromkeys(raw.values()):
        frames = frames_from_blocks([b for b in blocks if b.bus == name], [name])
        n = len(frames)
        info: dict = {"frames": n, "config": metadata.get(f"{BUS_METADATA_PREFIX}{name}", {})}
        info["error_frames"] = int(np.count_nonzero(frames.flags & FLAG_ERROR))
        gaps_seq, expected = 0, None
        for b in (b for b in blocks if b.bus == name):
            if expected is not None and b.first_sequence > expected:
                gaps_seq += int(b.first_sequence - expected)
            expected = int(b.first_sequence) + b.length.size
        stats = stored_stats.get(name, {})
        info["lost_frames"] = int(stats.get("lost_frames", gaps_seq) or 0)
        info["undecodable"] = undecodable_counts(stats)
        load_pct, no_load = recorded_bus_load(frames, info["config"],
                                              metadata.get(SESSION_METADATA, {}))
        info["bus_load_pct"] = None if load_pct is None else round(load_pct, 2)
        if no_load:
            info["bus_load_unknown"] = no_load
        if n:
            ts = frames.timestamp_ns
            t0 = int(ts[0]) if t0 is None else min(t0, int(ts[0]))
            t1 = int(ts[-1]) if t1 is None else max(t1, int(ts[-1]))
            info["duration_s"] = (int(ts[-1]) - int(ts[0])) / 1e9
            keys = frames.arbitration_id.astype(np.uint64) | (
                ((frames.flags & FLAG_EXTENDED) != 0).astype(np.uint64) << np.uint64(32))
            ids, per = np.unique(keys, return_counts=True)
            info["frames_per_id"] = {
                (f"{int(k) & 0x1FFFFFFF:08X}x" if int(k) >> 32 else f"{int(k):03X}"): int(c)
                for k, c in zip(ids, per, strict=True)}
            info["gaps"] = _gaps(ts, max_gaps)
        buses[name] = info
    decoded = {}
    for cid, ch in index.channels.items():
        if cid in raw:
            continue
        units = {k.removeprefix("unit."): v for k, v in ch.metadata.items()
                 if k.startswith("unit.")}
        decoded[ch.topic] = {"messages": counts.get(cid, 0), "units": units}
    return {
        "file": str(index.path), "size_bytes": index.file_size,
        "closed_cleanly": index.complete,
        "truncated_at": index.truncated_at,
        "start_ns": t0, "end_ns": t1,
        "duration_s": None if t0 is None else (t1 - t0) / 1e9,
        "buses": buses, "decoded_channels": decoded,
        "metadata": {k: v for k, v in metadata.items()
                     if not k.startswith((BUS_METADATA_PREFIX, BUS_STATS_PREFIX))},
        "attachments": [{"name": a.name, "kind": attachment_kind(a.media_type),
                         "size_bytes": len(a.data),
                         "sha256": hashlib.sha256(a.data).hexdigest()[:SHA256_PREFIX]}
                        for a in index.attachments],
        **damage_summary(index),
    }


def _gaps(ts: np.ndarray, max_gaps: int) -> list[dict]:
    if ts.size < 3:
        return []
    dt = np.diff(ts)
    limit = max(GAP_MIN_S * 1e9, 10 * float(np.median(dt)))
    where = np.flatnonzero(dt > limit)
    biggest = where[np.argsort(dt[where])[::-1][:max_gaps]]
    return [{"at_s": (int(ts[i]) - int(ts[0])) / 1e9, "length_s": int(dt[i]) / 1e9}
            for i in sorted(biggest)]


def format_summary(s: dict) -> str:
    """Human-readable form of `summarize()`."""
    lines = [f"{s['file']}  {s['size_bytes'] / 1e6:.2f} MB  "
             + ("closed cleanly" if s["closed_cleanly"]
                else f"NOT closed (torn at byte {s['truncated_at']}; run `rigval recover`)")]
    if s["duration_s"] is not None:
        from datetime import UTC, datetime
        start = datetime.fromtimestamp(s["start_ns"] / 1e9, UTC).isoformat(timespec="seconds")
        lines.append(f"start {start}  duration {s['duration_s']:.3f} s")
    for key, meta in s["metadata"].items():
        lines.append(f"metadata {key}: " + ", ".join(f"{k}={v}" for k, v in meta.items()))
    for name, b in s["buses"].items():
        cfg = b["config"]
        lines.append(f"bus {name}: {b['frames']} frames, {b['error_frames']} error frames, "
                     f"{b['lost_frames']} lost, interface {cfg.get('interface', '?')} "
                     f"{cfg.get('channel', '')}, dbc {cfg.get('dbc', '') or '-'}"
                     + (f", load {b['bus_load_pct']:.2f} %" if b["bus_load_pct"] is not None
                        else f", load n/a ({b['bus_load_unknown']})"))
        if b["undecodable"]:
            lines.append(f"    {describe_undecodable(name, b['undecodable'])}")
        for ident, n in list(b.get("frames_per_id", {}).items())[:40]:
            lines.append(f"    id {ident:>9}: {n}")
        for g in b.get("gaps", []):
            lines.append(f"    gap {g['length_s']:.3f} s at {g['at_s']:.3f} s")
    if s["decoded_channels"]:
        lines.append(f"decoded channels ({len(s['decoded_channels'])}):")
        for topic, d in s["decoded_channels"].items():
            lines.append(f"    {topic}: {d['messages']} messages")
    if s["attachments"]:
        lines.append(f"attachments ({len(s['attachments'])}):")
        for a in s["attachments"]:
            lines.append(f"    {a['name']}: {a['kind']}, {a['size_bytes']} bytes, "
                         f"sha256 {a['sha256']}")
    damage = damage_lines(s)
    if damage:
        lines.append(f"DAMAGED: {len(s['damaged_chunks'])} chunk(s), "
                     f"{len(s['damaged_records'])} unreadable record(s); `rigval recover` "
                     "saves the rest:")
        lines += [f"    {line}" for line in damage]
    return "\n".join(lines)
