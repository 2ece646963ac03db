"""Sessions of several recording files: the rotated segments of one logging session.

Paths (files, directories) -> sessions: the files grouped by the `session_id` the rotation
writes (`rigval.acquisition.rotation`), each session's segments ordered by their `segment`
number and checked for continuity (a missing segment is named by the `previous_file` of the
one after it). A session is then read segment after segment with the reader's own functions:
`iter_blocks` holds a few chunks at a time in file order, `iter_frames` reads the chunks of
all segments in time order (`time_order`), whatever order the files hold their blocks in.
"""

import re
from collections.abc import Iterator, Sequence
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from cantools.database.can import Database

from rigval.acquisition import recording_reader as reader
from rigval.acquisition.raw_frames import RawFrames
from rigval.acquisition.recording_damage import damage_lines, damage_summary
from rigval.acquisition.recording_format import (
    PREVIOUS_FILE_KEY,
    SEGMENT_KEY,
    SESSION_ID_KEY,
    SESSION_METADATA,
    DecodedBlock,
)
from rigval.acquisition.recording_index import prefetch_chunks
from rigval.acquisition.time_order import PlannedChunk, chunk_plan, merge_chunks
from rigval.base.errors import RigvalError
from rigval.base.storage import UrlPath, as_path

RECORDING_SUFFIX = ".mcap"
_READ_AHEAD = 3  # chunks of a remote session read ahead of the one being merged
_NUMBERED = re.compile(r"(?P<stem>.*-)(?P<k>\d{4,})(?P<suffix>\.[^.]+)")


@dataclass
class Segment:
    """One file of a session: its scan, session metadata and place in the session."""

    path: Path | UrlPath
    index: reader.RecordingIndex | None  # None: not readable (kept for a batch to report)
    metadata: dict[str, str]  # the file's `session` record
    number: int | None  # `segment` (None: a file the rotation did not write)
    previous_file: str | None

    @classmethod
    def open(cls, path: str | Path | UrlPath, skip_damaged: bool = False) -> "Segment":
        """Scan one file (RigvalError for a file that is not a recording); `skip_damaged`:
        its readers use the intact rest of a damaged file (`reader.scan`)."""
        return cls.of(reader.scan(path, skip_damaged))

    @classmethod
    def of(cls, index: reader.RecordingIndex) -> "Segment":
        """The segment of a scanned file."""
        meta = next((dict(m.metadata) for m in index.metadata if m.name == SESSION_METADATA),
                    {})
        number = meta.get(SEGMENT_KEY)
        if number is not None and not number.isdigit():
            raise RigvalError(f"{index.path}: session metadata segment={number!r} is not a "
                              "number")
        return cls(index.path, index, meta, int(number) if number is not None else None,
                   meta.get(PREVIOUS_FILE_KEY))

    def session_key(self) -> tuple:
        """What the segments of one session share: the session id (files from before it:
        start time and host); a file without a segment number is a session of its own."""
        if self.number is None:
            return ("file", str(self.path.resolve()))
        if SESSION_ID_KEY in self.metadata:
            return ("id", self.metadata[SESSION_ID_KEY])
        return ("start", self.metadata.get("start_time"), self.metadata.get("host"))


@dataclass
class SessionFiles:
    """The segments of one session in order, and the names of the missing ones."""

    segments: list[Segment]
    missing: list[str] = field(default_factory=list)

    @property
    def paths(self) -> list[Path | UrlPath]:
        return [s.path for s in self.segments]

    @property
    def label(self) -> str:
        return session_label(self.paths)

    @property
    def stem(self) -> str:
        return session_stem(self.paths)

    @property
    def first_index(self) -> reader.RecordingIndex:
        """The first segment's scan: what every segment attaches alike (DBCs, maps, files)."""
        return self.segments[0].index

    @property
    def complete(self) -> bool:
        """Every segment was closed properly."""
        return all(s.index.complete for s in self.segments)

    def metadata(self) -> dict[str, str]:
        """The session's metadata (its first segment's, without the per-file keys)."""
        meta = dict(self.segments[0].metadata)
        for key in (SEGMENT_KEY, PREVIOUS_FILE_KEY):
            meta.pop(key, None)
        return meta

    def gap_warnings(self) -> list[str]:
        """One line per missing segment, for a report's warnings."""
        return [f"segment file {name} is missing: the session has a gap there"
                for name in self.missing]

    def bus_dbcs(self) -> dict[str, Database]:
        """Bus name -> DBC, from the first segment (every segment attaches the same)."""
        return reader.bus_dbcs(self.first_index)

    def buses(self) -> list[str]:
        """Raw-layer bus names in the order the segments declare them."""
        return list(dict.fromkeys(name for s in self.segments
                                  for name in s.index.raw_channels().values()))

    def iter_blocks(self, bus: str | list[str] | None = None) -> Iterator[DecodedBlock]:
        """The raw blocks of the whole session (of `bus`, if given), segment after segment."""
        for s in self.segments:
            yield from reader.iter_blocks(s.path, bus, s.index)

    def iter_frames(self, bus: str | list[str] | None = None, block_parts: bool = True
                    ) -> Iterator[RawFrames]:
        """The raw frames of the whole session (of `bus`, if given) in time order, as parts
        that follow each other in time (about a block each; `block_parts` False: as large
        as the merge lets go), whatever order the files hold their blocks in: the chunks of
        every segment are read by start time, about a chunk held at a time
        (`time_order.merge_chunks`)."""
        wanted = None if bus is None else {bus} if isinstance(bus, str) else set(bus)
        names = [n for n in self.buses() if wanted is None or n in wanted]
        plan = chunk_plan(s.index.chunks for s in self.segments)
        return merge_chunks(self._chunk_frames(plan, bus, wanted, names),
                            [p.start_ns for p in plan], self.label, block_parts)

    def _chunk_frames(self, plan: list[PlannedChunk], bus, wanted: set[str] | None,
                      names: list[str]) -> Iterator[tuple[RawFrames, np.ndarray]]:
        """Each planned chunk's frames (of `bus`) and its blocks' first frame times
        (`recording_reader.read_chunk_frames`), one chunk at a time; every segment's
        `frames_read` counts the frames read, as a whole read would."""
        channel_ids = []  # per segment: the raw channels read
        for s in self.segments:
            raw = {cid: n for cid, n in s.index.raw_channels().items()
                   if wanted is None or n in wanted}
            s.index.frames_read.update(dict.fromkeys(raw.values(), 0))
            channel_ids.append(set(raw))

        def read(k: int) -> tuple[RawFrames, np.ndarray]:
            for ahead in plan[k + 1:k + 1 + _READ_AHEAD]:  # remote files: download meanwhile
                prefetch_chunks(self.segments[ahead.segment].index, [ahead.ref],
                                channel_ids[ahead.segment])
            p = plan[k]
            return reader.read_chunk_frames(self.segments[p.segment].index, bus, p.ref, names)

        # the next chunk is read (decompressed, checked, joined: zstd, crc32 and numpy's
        # copies release the GIL) while the caller works on this one; every file access is
        # in that one thread, in plan order
        with ThreadPoolExecutor(max_workers=1) as pool:
            pending = None
            for k in range(len(plan)):
                ahead = pool.submit(read, k)
                if pending is not None:
                    yield pending.result()
                pending = ahead
            if pending is not None:
                yield pending.result()

    def damage_lines(self) -> list[str]:
        """One line per damaged chunk skipped so far (segments scanned with skip_damaged)."""
        return [line for s in self.segments
                for line in damage_lines(damage_summary(s.index))]


def session_label(paths: Sequence[Path | UrlPath]) -> str:
    """A session in messages: its one file, else its first file and how many follow."""
    return str(paths[0]) if len(paths) == 1 else f"{paths[0]} (+{len(paths) - 1} segments)"


def session_stem(paths: Sequence[Path | UrlPath]) -> str:
    """A session's name: its file's stem; of several segments, the first one's stem without
    its segment number."""
    first = as_path(paths[0])
    stem = first.stem
    m = _NUMBERED.fullmatch(first.name)
    return m["stem"].rstrip("-") if len(paths) > 1 and m else stem


def find_recordings(paths: Sequence[str | Path | UrlPath]) -> list[Path | UrlPath]:
    """Files as given, directories (or URL prefixes) expanded to their *.mcap files
    (recursively, sorted), all made absolute (a remote worker resolves relative paths from
    its own cwd), no repeats."""
    out: list[Path | UrlPath] = []
    for raw in paths:
        p = as_path(raw)
        if p.is_dir():  # a listing holds files only: no request per remote file
            found = sorted(f.absolute() for f in p.rglob(f"*{RECORDING_SUFFIX}")
                           if isinstance(f, UrlPath) or f.is_file())
            if not found:
                raise RigvalError(f"no {RECORDING_SUFFIX} recordings in directory {p}")
            out.extend(found)
        elif p.is_file():
            out.append(p.absolute())
        else:
            raise RigvalError(f"recording not found: {p}")
    seen: set[Path | UrlPath] = set()
    return [p for p in out if not (p.resolve() in seen or seen.add(p.resolve()))]


def group_sessions(paths: Sequence[str | Path], allow_gaps: bool = False,
                   keep_unreadable: bool = False, skip_damaged: bool = False
                   ) -> list[SessionFiles]:
    """Every session among `paths` (files and directories), in the order of their first file;
    a missing segment is a RigvalError naming its file unless `allow_gaps`. With
    `keep_unreadable`, a file that is no recording is a session of its own (no scan);
    `skip_damaged` as for `Segment.open`."""
    groups: dict[tuple, list[Segment]] = {}
    for path in find_recordings(paths):
        try:
            segment = Segment.open(path, skip_damaged)
        except RigvalError:
            if not keep_unreadable:
                raise
            segment = Segment(path, None, {}, None, None)
        groups.setdefault(segment.session_key(), []).append(segment)
    return [_ordered(segments, allow_gaps) for segments in groups.values()]


def open_session(paths: "Sequence[str | Path] | str | Path | UrlPath | SessionFiles",
                 allow_gaps: bool = False, skip_damaged: bool = False) -> SessionFiles:
    """The one session that `paths` form: one file alone (read as it is, even a single
    segment), or a directory / several files holding the segments of one session; an
    opened SessionFiles is returned as it is. `skip_damaged` as for `Segment.open`."""
    if isinstance(paths, SessionFiles):
        return paths
    paths = [paths] if isinstance(paths, str | Path | UrlPath) else list(paths)
    if len(paths) == 1 and as_path(paths[0]).is_file():
        return SessionFiles([Segment.open(as_path(paths[0]), skip_damaged)])
    sessions = group_sessions(paths, allow_gaps, skip_damaged=skip_damaged)
    if len(sessions) > 1:
        names = ", ".join(s.segments[0].path.name for s in sessions[:3])
        raise RigvalError(f"{', '.join(map(str, paths))}: {len(sessions)} sessions, not one "
                          f"(first files {names}{', ...' if len(sessions) > 3 else ''}): "
                          "give one session's files, or use rigval batch")
    return sessions[0]


def _ordered(segments: list[Segment], allow_gaps: bool) -> SessionFiles:
    """The segments by number, checked: no number twice, none missing from 1 on."""
    if len(segments) == 1 and segments[0].number is None:
        return SessionFiles(segments)
    segments = sorted(segments, key=lambda s: s.number)
    missing: list[str] = []
    expected = 1
    for i, s in enumerate(segments):
        if i and s.number == segments[i - 1].number:
            raise RigvalError(f"{s.path}: segment {s.number} of the session twice "
                              f"(also {segments[i - 1].path.name})")
        for k in range(expected, s.number):
            missing.append(_segment_name(s, k))
        expected = s.number + 1
    if missing and not allow_gaps:
        more = f" and {len(missing) - 1} more" if len(missing) > 1 else ""
        raise RigvalError(f"segment file {missing[0]}{more} missing from the session in "
                          f"{segments[0].path.parent} (--allow-gaps analyses the rest)")
    return SessionFiles(segments, missing)


def _segment_name(after: Segment, k: int) -> str:
    """The file name of missing segment k, told by the segment after the gap: its
    `previous_file` for k = number - 1, else its own name renumbered."""
    if k == after.number - 1 and after.previous_file:
        return after.previous_file
    m = _NUMBERED.fullmatch(after.path.name)
    return f"{m['stem']}{k:04d}{m['suffix']}" if m else f"segment {k}"


def summarize_session(session: SessionFiles, max_gaps: int = 10,
                      check_chunks: bool | None = None) -> dict:
    """`rigval info` of a session: its files, missing segments, time span and per-bus totals,
    and each segment's own summary (`recording_info.summarize`, `check_chunks` as there)."""
    from rigval.acquisition.recording_info import summarize

    parts = [summarize(s.path, max_gaps, s.index, check_chunks) for s in session.segments]
    starts = [s["start_ns"] for s in parts if s["start_ns"] is not None]
    ends = [s["end_ns"] for s in parts if s["end_ns"] is not None]
    totals: dict[str, dict[str, int]] = {}
    for s in parts:
        for bus, b in s["buses"].items():
            t = totals.setdefault(bus, {"frames": 0, "error_frames": 0, "lost_frames": 0})
            for key in t:
                t[key] += int(b[key])
    return {
        "session": session.label, "files": [str(p) for p in session.paths],
        "missing_files": list(session.missing), "closed_cleanly": session.complete,
        "start_ns": min(starts, default=None), "end_ns": max(ends, default=None),
        "duration_s": (max(ends) - min(starts)) / 1e9 if starts else None,
        "buses": totals, "metadata": session.metadata(), "segments": parts,
    }


def format_session_summary(s: dict) -> str:
    """Human-readable form of `summarize_session()`: the session, then every segment."""
    from rigval.acquisition.recording_info import format_summary

    lines = [f"session of {len(s['files'])} files ({s['session']}), "
             + ("closed cleanly" if s["closed_cleanly"] else "NOT all closed cleanly")
             + ("" if s["duration_s"] is None else f", duration {s['duration_s']:.3f} s")]
    lines += [f"missing segment file: {name}" for name in s["missing_files"]]
    lines += [f"bus {bus}: {t['frames']} frames, {t['error_frames']} error frames, "
              f"{t['lost_frames']} lost (all segments)" for bus, t in s["buses"].items()]
    for part in s["segments"]:
        lines += ["", format_summary(part)]
    return "\n".join(lines)
