"""What damage in a recording cost its readers, in words: one entry per damaged chunk (where,
when, what it held, what was kept, frames lost where known) for `rigval info`, the analysis
warnings, `rigval export` and `rigval recover`, and the one-line error of a reader."""

from datetime import UTC, datetime
from pathlib import Path

from rigval.acquisition.mcap_chunks import DamagedChunk
from rigval.acquisition.recording_format import stored_stats


def damage_entry(index, damaged: DamagedChunk, frames_lost: dict[str, int] | None = None
                 ) -> dict:
    """A JSON-ready description of one damaged chunk of the scanned recording `index`."""
    ref = damaged.ref
    t0 = min((c.start_ns for c in index.chunks if c.start_ns is not None), default=None)
    known = ref.start_ns is not None and t0 is not None
    return {
        "chunk": ref.number, "offset": ref.offset, "reason": damaged.reason,
        "start_ns": ref.start_ns, "end_ns": ref.end_ns,
        "start_s": (ref.start_ns - t0) / 1e9 if known else None,
        "end_s": (ref.end_ns - t0) / 1e9 if known else None,
        "held": {_label(index, cid): n for cid, n in ref.channels.items()},
        "kept": {_label(index, cid): n for cid, n in damaged.kept.items()},
        "frames_lost": frames_lost or {},
    }


def damage_entries(index) -> list[dict]:
    """Every damaged chunk the readers of `index` met, in file order; a bus's frames lost
    (stored statistics minus frames read) go to the one damaged chunk that lost its blocks."""
    damaged = sorted(index.damaged.values(), key=lambda d: d.ref.number)
    lost = lost_frames(index)
    bus_of = index.raw_channels()
    losers = {bus: [d.ref.number for d in damaged if _may_lose(d, bus, bus_of)] for bus in lost}
    return [damage_entry(index, d, {bus: n for bus, n in lost.items()
                                    if losers[bus] == [d.ref.number]}) for d in damaged]


def lost_frames(index) -> dict[str, int]:
    """Bus -> frames its `bus_stats` record counts beyond the frames last read (damage)."""
    stored = {bus: record.get("frames", "") for bus, record in stored_stats(index).items()}
    out = {}
    for bus, read in index.frames_read.items():
        frames = stored.get(bus, "")
        if frames.isdigit() and int(frames) > read:
            out[bus] = int(frames) - read
    return out


def damage_summary(index) -> dict:
    """JSON-ready: the damaged chunks readers of `index` met, its unreadable top-level
    records, and the frames each bus lost to damage where its statistics tell."""
    return {"damaged_chunks": damage_entries(index),
            "damaged_records": list(index.damaged_records), "frames_lost": lost_frames(index)}


def damage_lines(summary: dict) -> list[str]:
    """`damage_summary` as lines: one per damaged chunk and unreadable record, and the
    frames a bus lost where no single chunk accounts for them."""
    entries = summary["damaged_chunks"]
    lines = [damage_line(e) for e in entries]
    lines += [f"unreadable {what} (skipped)" for what in summary["damaged_records"]]
    told = {bus for e in entries for bus in e["frames_lost"]}
    lines += [f"{n:,} frames of bus {bus} lost to damaged chunks (bus_stats minus frames read)"
              for bus, n in summary["frames_lost"].items() if bus not in told]
    return lines


def damage_line(entry: dict) -> str:
    """`chunk #N at byte B, <time range>: <reason>; held ...; kept ...; frames lost`."""
    if entry["start_ns"] is None:
        when = "time range unknown"
    else:
        span = (f"{entry['start_s']:.3f}-{entry['end_s']:.3f} s, "
                if entry["start_s"] is not None else "")
        when = f"{span}{_utc(entry['start_ns'])} to {_utc(entry['end_ns'])}"
    line = f"chunk #{entry['chunk']} at byte {entry['offset']}, {when}: {entry['reason']}"
    if entry["held"]:
        line += "; held " + ", ".join(f"{n:,} {what}" for what, n in entry["held"].items())
    if any(entry["kept"].values()):
        line += ("; kept " + ", ".join(f"{n:,} {what}" for what, n in entry["kept"].items())
                 + " from before the damage")
    for bus, n in entry["frames_lost"].items():
        line += f"; {n:,} frames of bus {bus} lost"
    return line


def damage_message(path: str | Path, entries: list[dict]) -> str:
    """The one-line error for a damaged recording: the first damaged chunk, and what to do."""
    more = f" (and {len(entries) - 1} more)" if len(entries) > 1 else ""
    return (f"{path}: damaged {damage_line(entries[0])}{more}; run `rigval recover {path} "
            "-o OUT.mcap` to save the intact rest, or use --skip-damaged (analyze, export)")


def _label(index, cid: int) -> str:
    bus = index.raw_channels().get(cid)
    if bus is not None:
        return f"raw blocks of bus {bus}"
    channel = index.channels.get(cid)
    return f"frames of {channel.topic}" if channel is not None else f"messages of channel {cid}"


def _may_lose(damaged: DamagedChunk, bus: str, bus_of: dict[int, str]) -> bool:
    """Whether the chunk lost raw blocks of `bus` (an unknown layout: it may have)."""
    held = damaged.ref.channels
    if not held:
        return True
    return any(bus_of.get(cid) == bus and n > damaged.kept.get(cid, 0) for cid, n in held.items())


def _utc(ns: int) -> str:
    return datetime.fromtimestamp(ns / 1e9, UTC).isoformat(timespec="milliseconds").replace(
        "+00:00", "Z")
