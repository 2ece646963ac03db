"""Summary of a recording for `rigval info`: buses, frames per bus and ID, duration, bus
load, decoded channels, metadata, attachments, lost frames, frames that do not fit their DBC
message, reception gaps and damaged chunks (the rest of a damaged recording is still
summarised)."""

import hashlib
from pathlib import Path

from rigval.acquisition.bus_load import load_bitrates
from rigval.acquisition.bus_tally import GAPS_KEPT, BusFigures, BusTally
from rigval.acquisition.recording_damage import damage_lines, damage_summary
from rigval.acquisition.recording_format import (
    BUS_METADATA_PREFIX,
    BUS_STATS_PREFIX,
    BUS_TALLY_PREFIX,
    SESSION_METADATA,
    attachment_kind,
    describe_undecodable,
    undecodable_counts,
)
from rigval.acquisition.recording_reader import (
    RecordingIndex,
    frames_from_blocks,
    iter_blocks,
    iter_chunks,
    scan,
)

SHA256_PREFIX = 12  # hex digits of an attachment's SHA-256 shown (enough to tell files apart)


def _stored_figures(index: RecordingIndex, buses) -> dict[str, BusFigures] | None:
    """Every raw bus's figures as the writer stored them at close, or None where a bus has
    none (or the file was not closed, or is damaged): then the blocks are read."""
    if not index.complete or index.damaged or index.damaged_records:
        return None
    records = {m.name.removeprefix(BUS_TALLY_PREFIX): dict(m.metadata) for m in index.metadata
               if m.name.startswith(BUS_TALLY_PREFIX)}
    out = {}
    for name in buses:
        figures = BusFigures.from_record(records.get(name, {}))
        if figures is None:
            return None
        out[name] = figures
    return out


def _read_figures(index: RecordingIndex, path, buses) -> dict[str, BusFigures]:
    """Every raw bus's figures, read block by block; a bus whose blocks are not in time
    order is read again whole and sorted (`frames_from_blocks`)."""
    tallies = {name: BusTally() for name in buses}
    for b in iter_blocks(path, None, index):
        tally = tallies.get(b.bus)
        if tally is None:
            continue  # a block naming no declared bus
        tally.add_sequence(int(b.first_sequence), b.length.size)
        tally.add(b.timestamp_ns, b.arbitration_id, b.flags, b.length)
    for name, tally in list(tallies.items()):
        if tally.ordered:
            continue
        frames = frames_from_blocks(list(iter_blocks(path, name, index)), [name])
        sorted_tally = BusTally()
        sorted_tally.figures.sequence_gaps = tally.figures.sequence_gaps
        sorted_tally.add(frames.timestamp_ns, frames.arbitration_id, frames.flags,
                         frames.length)
        tallies[name] = sorted_tally
    return {name: tally.finish() for name, tally in tallies.items()}


def summarize(path: str | Path, max_gaps: int = GAPS_KEPT, index: RecordingIndex | None = None
              ) -> dict:
    """A JSON-ready description of the recording at `path` (`index`: its scan with
    skip_damaged, if made already); every chunk is checked and the damaged ones are listed
    (`damaged_chunks`), the rest summarised. The buses' figures come from the writer's
    `bus_tally.<bus>` records (else the raw layer is read a block at a time: `BusTally`),
    the decoded layer's counts from the chunk indexes."""
    index = index or scan(path, skip_damaged=True)
    raw = index.raw_channels()
    counts = index.message_counts()
    metadata = {m.name: dict(m.metadata) for m in index.metadata}
    stored_stats = {k.removeprefix(BUS_STATS_PREFIX): v for k, v in metadata.items()
                    if k.startswith(BUS_STATS_PREFIX)}
    configs = {name: metadata.get(f"{BUS_METADATA_PREFIX}{name}", {})
               for name in dict.fromkeys(raw.values())}
    session = metadata.get(SESSION_METADATA, {})
    rates = {name: load_bitrates(cfg, session) for name, cfg in configs.items()}
    figures = _stored_figures(index, configs)
    if figures is not None:
        for _ in iter_chunks(index, set(index.channels)):
            pass  # read every chunk to check it
        if index.damaged or index.damaged_records:
            figures = None  # what the damage cost: from the intact blocks
    if figures is None:
        figures = _read_figures(index, path, configs)
        for _ in iter_chunks(index, set(index.channels) - set(raw)):
            pass  # the decoded layer's chunks: read to check them
    buses = {}
    t0 = t1 = None
    for name, tally in figures.items():
        info: dict = {"frames": tally.frames, "config": configs[name],
                      "error_frames": tally.error_frames}
        stats = stored_stats.get(name, {})
        info["lost_frames"] = int(stats.get("lost_frames", tally.sequence_gaps) or 0)
        info["undecodable"] = undecodable_counts(stats)
        bitrates, no_load = rates[name]
        load_pct, no_load = tally.bus_load(bitrates) if bitrates is not None else (None, no_load)
        info["bus_load_pct"] = None if load_pct is None else round(load_pct, 2)
        if no_load:
            info["bus_load_unknown"] = no_load
        if tally.frames:
            t0 = tally.first_ns if t0 is None else min(t0, tally.first_ns)
            t1 = tally.last_ns if t1 is None else max(t1, tally.last_ns)
            info["duration_s"] = (tally.last_ns - tally.first_ns) / 1e9
            info["frames_per_id"] = {
                (f"{k & 0x1FFFFFFF:08X}x" if k >> 32 else f"{k:03X}"): c
                for k, c in sorted(tally.per_id.items())}
            info["gaps"] = tally.gap_list(max_gaps)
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
                     if not k.startswith((BUS_METADATA_PREFIX, BUS_STATS_PREFIX,
                                          BUS_TALLY_PREFIX))},
        "attachments": [{"name": a.name, "kind": attachment_kind(a.media_type),
                         "size_bytes": len(a.data),
                         "sha256": hashlib.sha256(a.data).hexdigest()[:SHA256_PREFIX]}
                        for a in index.attachments],
        **damage_summary(index),
    }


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
