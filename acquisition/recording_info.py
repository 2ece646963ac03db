"""Summary of a recording for `rigval info`: buses, frames per bus and ID, duration, bus
load, decoded channels, metadata, attachments, lost frames, frames that do not fit their DBC
message, reception gaps and damaged chunks (the rest of a damaged recording is still
summarised)."""

import hashlib
from pathlib import Path

import numpy as np

from rigval.acquisition.bus_load import bus_seconds, load_bitrates
from rigval.acquisition.raw_frames import FLAG_ERROR, FLAG_EXTENDED
from rigval.acquisition.recording_damage import damage_lines, damage_summary
from rigval.acquisition.recording_format import (
    BUS_METADATA_PREFIX,
    BUS_STATS_PREFIX,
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
GAP_MIN_S = 0.5  # a pause longer than this (and 10x the bus's median interval) is a gap
_FAST_NS = int(GAP_MIN_S * 1e9) // 10  # intervals up to this cannot make the limit exceed GAP_MIN_S


class _BusTally:
    """One bus's figures for `summarize`, added up frames in time order, a block at a
    time: memory follows the IDs and the intervals longer than _FAST_NS, not the frames."""

    def __init__(self, rates: tuple[int, int | None] | None):
        self.rates = rates  # bit rates for the bus load, None: no load
        self.frames = self.error_frames = self.fast = 0
        self.sequence_gaps = 0
        self.expected: int | None = None  # the next block's first sequence number
        self.first_ns = self.last_ns = None
        self.max_fast = 0
        self.slow_at: list[np.ndarray] = []  # time before each interval > _FAST_NS
        self.slow_dt: list[np.ndarray] = []
        self.per_id: dict[int, int] = {}
        self.busy_s = 0.0

    def add_sequence(self, first_sequence: int, n: int) -> None:
        """Count the frames a block's sequence numbers say were lost before it."""
        if self.expected is not None and first_sequence > self.expected:
            self.sequence_gaps += first_sequence - self.expected
        self.expected = first_sequence + n

    def in_order(self, ts: np.ndarray) -> bool:
        """Whether frames at `ts` continue the bus in time order (else the tally is void)."""
        return (self.last_ns is None or not ts.size or int(ts[0]) >= self.last_ns) and bool(
            (ts[1:] >= ts[:-1]).all())

    def add(self, ts: np.ndarray, ids: np.ndarray, flags: np.ndarray, length: np.ndarray
            ) -> None:
        """Frames that follow the ones added so far in time."""
        if not ts.size:
            return
        self.frames += ts.size
        self.error_frames += int(np.count_nonzero(flags & FLAG_ERROR))
        keys = ids.astype(np.uint64) | (((flags & FLAG_EXTENDED) != 0).astype(np.uint64)
                                        << np.uint64(32))
        for k, c in zip(*np.unique(keys, return_counts=True), strict=True):
            self.per_id[int(k)] = self.per_id.get(int(k), 0) + int(c)
        if self.rates is not None:  # the first frame of the bus fills no time
            first = self.first_ns is None
            self.busy_s += bus_seconds(flags[first:], length[first:], *self.rates)
        before = ts if self.last_ns is None else np.concatenate([[self.last_ns], ts])
        dt = np.diff(before)
        fast = dt <= _FAST_NS
        self.fast += int(np.count_nonzero(fast))
        if fast.any():
            self.max_fast = max(self.max_fast, int(dt[fast].max()))
        self.slow_at.append(before[:-1][~fast])
        self.slow_dt.append(dt[~fast])
        self.first_ns = int(ts[0]) if self.first_ns is None else self.first_ns
        self.last_ns = int(ts[-1])

    def bus_load(self) -> tuple[float | None, str]:
        """(load in %, "") over the bus's time line, or (None, why not)."""
        span_s = (self.last_ns - self.first_ns) / 1e9 if self.frames > 1 else 0.0
        if span_s <= 0:
            return None, "fewer than two frame times"
        return 100.0 * self.busy_s / span_s, ""

    def gaps(self, max_gaps: int) -> list[dict]:
        """The longest pauses (at most max_gaps, in time order): longer than GAP_MIN_S and
        10x the median interval."""
        if self.frames < 3:
            return []
        at = np.concatenate(self.slow_at)
        dt = np.concatenate(self.slow_dt)
        n = self.frames - 1
        limit = GAP_MIN_S * 1e9
        if n // 2 >= self.fast:  # the median lies among the slow intervals: find it
            slow = np.sort(dt)
            values = [self.max_fast if k < self.fast else slow[k - self.fast]
                      for k in ((n - 1) // 2, n // 2)]
            limit = max(limit, 10 * float(np.median(np.array(values, np.int64))))
        where = np.flatnonzero(dt > limit)
        biggest = where[np.argsort(dt[where])[::-1][:max_gaps]]
        return [{"at_s": (int(at[i]) - self.first_ns) / 1e9, "length_s": int(dt[i]) / 1e9}
                for i in sorted(biggest)]


def _bus_tallies(index: RecordingIndex, path, rates: dict) -> dict[str, _BusTally]:
    """Every raw bus's tally, read block by block; a bus whose blocks are not in time order
    is read again whole and sorted (`frames_from_blocks`)."""
    tallies = {name: _BusTally(r) for name, r in rates.items()}
    unordered: set[str] = set()
    for b in iter_blocks(path, None, index):
        tally = tallies.get(b.bus)
        if tally is None:
            continue  # a block naming no declared bus
        tally.add_sequence(int(b.first_sequence), b.length.size)
        if b.bus in unordered:
            continue
        ts = b.timestamp_ns
        if not tally.in_order(ts):
            unordered.add(b.bus)
            continue
        tally.add(ts, b.arbitration_id, b.flags, b.length)
    for name in unordered:
        frames = frames_from_blocks(list(iter_blocks(path, name, index)), [name])
        sorted_tally = _BusTally(rates[name])
        sorted_tally.sequence_gaps = tallies[name].sequence_gaps
        sorted_tally.add(frames.timestamp_ns, frames.arbitration_id, frames.flags,
                         frames.length)
        tallies[name] = sorted_tally
    return tallies


def summarize(path: str | Path, max_gaps: int = 10, index: RecordingIndex | None = None
              ) -> dict:
    """A JSON-ready description of the recording at `path` (`index`: its scan with
    skip_damaged, if made already); every chunk is checked and the damaged ones are listed
    (`damaged_chunks`), the rest summarised. The raw layer is read a block at a time
    (`_BusTally`), the decoded layer's counts come from the chunk indexes."""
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
    tallies = _bus_tallies(index, path, {name: r for name, (r, _) in rates.items()})
    for _ in iter_chunks(index, set(index.channels) - set(raw)):
        pass  # the decoded layer's chunks: read to check them
    buses = {}
    t0 = t1 = None
    for name, tally in tallies.items():
        info: dict = {"frames": tally.frames, "config": configs[name],
                      "error_frames": tally.error_frames}
        stats = stored_stats.get(name, {})
        info["lost_frames"] = int(stats.get("lost_frames", tally.sequence_gaps) or 0)
        info["undecodable"] = undecodable_counts(stats)
        load_pct, no_load = tally.bus_load() if tally.rates is not None else rates[name]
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
            info["gaps"] = tally.gaps(max_gaps)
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
