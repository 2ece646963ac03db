"""`RecordingWriter`: writes a rigval MCAP recording (raw blocks, decoded layer, DBCs, metadata).

Loggers, the virtual rig's recorder and `rigval import` all feed it `RawFrames` blocks or
python-can Messages. Chunks are closed at least every `chunk_s` (crash safety: a
SIGKILL loses at most that much), and the file stays readable after a write error.
"""

import contextlib
import os
import stat
import time
from collections.abc import Mapping, Sequence
from dataclasses import replace
from pathlib import Path
from typing import BinaryIO

import can
import numpy as np
from cantools.database.can import Database

import rigval
from rigval.acquisition.attachments import attach
from rigval.acquisition.bus_tally import BusTally
from rigval.acquisition.can_messages import frames_from_messages
from rigval.acquisition.dbc import canonical_names, load_dbc_texts
from rigval.acquisition.decoded_layer import DecodedSchema, encode_pages, message_schema
from rigval.acquisition.mcap_records import McapRecordWriter
from rigval.acquisition.raw_frames import RawFrames
from rigval.acquisition.recording_format import (
    ATTACHMENT_KEY_SUFFIX,
    BUS_METADATA_PREFIX,
    BUS_STATS_PREFIX,
    DBC_STRICT_KEY,
    FORMAT_VERSION,
    PROFILE,
    RAW_SCHEMA_NAME,
    SESSION_METADATA,
    UNDECODABLE_PREFIX,
    SessionFiles,
    check_bus_name,
    decoded_topic,
    encode_block,
    raw_schema_data,
    raw_topic,
)
from rigval.acquisition.signal_decoder import count_undecodable, decode_frames
from rigval.base.errors import RigvalError

LIBRARY = f"rigval/{rigval.__version__}"
RAW_GROUP = "raw"
DECODE_BATCH_FRAMES = 50_000  # decode earlier than the chunk close if this many are pending
DECODED_GROUP = "decoded"


class _Bus:
    def __init__(self, name: str, raw_channel: int):
        self.name = name
        self.raw_channel = raw_channel
        self.next_sequence = 0
        self.frames = 0
        self.db: Database | None = None  # the bus's DBC(s), if any: frames are decoded
        self.decode = False  # write the decoded layer (else only count undecodable frames)
        self.decoded: dict[str, tuple[int, DecodedSchema]] = {}  # message -> channel, schema
        self.undecodable: dict[str, int] = {}  # message -> frames that do not fit it
        self.stats: dict[str, str] = {}  # `write_bus_stats`, written at close
        self.pending: list[RawFrames] = []  # blocks not yet decoded (decoded in batches)
        self.pending_frames = 0
        self.tally = BusTally()  # the bus's figures, stored at close in `bus_stats.<bus>`


class RecordingWriter:
    """Writes one recording to a path or an open binary file (written in order, so a pipe
    will do), which `close()` closes. Use as a context manager or call `close()`."""

    def __init__(self, path: str | os.PathLike | BinaryIO, *, chunk_s: float = 0.5,
                 chunk_bytes: int = 4 << 20, fsync: bool = False):
        self._owns_path = isinstance(path, str | os.PathLike)
        if self._owns_path:
            self.path = Path(path)
            try:
                self._file = open(self.path, "wb")  # noqa: SIM115 - closed in close()
            except OSError as exc:
                raise RigvalError(f"cannot write {self.path}: {exc.strerror}") from None
        else:
            self.path = Path(str(getattr(path, "name", "<stream>")))
            self._file = path
        self.chunk_s = chunk_s
        self._broken = False
        self._closed = False
        self._attached: dict[str, tuple[bytes, str]] = {}  # name -> content, media type
        self._buses: dict[str, _Bus] = {}
        self._raw_schema = 0
        self.frames_written = 0
        self.first_ns: int | None = None
        self.last_ns: int | None = None
        self._guard(lambda: setattr(self, "_w", McapRecordWriter(
            self._file, profile=PROFILE, library=LIBRARY, chunk_bytes=chunk_bytes,
            fsync=fsync)))

    # -- errors ------------------------------------------------------------------------
    def _guard(self, action):
        if self._broken:
            raise RigvalError(f"{self.path}: writing stopped after an earlier write error")
        try:
            return action()
        except OSError as exc:
            self._broken = True
            left = "; nothing was recorded, no file is left" if self._remove_if_empty() else ""
            raise RigvalError(f"write to {self.path} failed: {exc.strerror or exc}{left}"
                              ) from None

    def _remove_if_empty(self) -> bool:
        """After a write error: close the file and remove it when it holds no whole chunk
        (nothing `rigval recover` could read); True when it was removed. Only a regular file
        this writer opened is removed: never a device such as /dev/full, nor a stream the
        caller opened."""
        writer = getattr(self, "_w", None)
        end = writer.first_chunk_end if writer is not None else None
        if not self._owns_path:
            return False  # a stream the caller opened: the caller decides
        with contextlib.suppress(OSError):
            self._file.close()
        try:
            info = self.path.stat()
            if not stat.S_ISREG(info.st_mode) or (end is not None and info.st_size >= end):
                return False
            self.path.unlink()
        except OSError:
            return False  # cannot tell or cannot remove: the file stays, as before
        return True

    @property
    def bytes_written(self) -> int:
        return self._w.bytes_written + self._w.pending_bytes

    @property
    def buses(self) -> list[str]:
        return list(self._buses)

    def next_sequence(self, bus: str) -> int:
        return self._buses[bus].next_sequence

    # -- set-up ------------------------------------------------------------------------
    def add_bus(self, name: str, *, dbcs: Sequence[tuple[str, str]] = (),
                config: Mapping[str, str] | None = None, decode: bool = True,
                first_sequence: int = 0, strict: bool = True) -> None:
        """Declare a bus: its raw channel, its DBCs (attached; (file name, text) pairs,
        parsed with cantools' `strict`), its configuration (metadata `bus.<name>`) and,
        unless `decode` is False, one decoded channel per DBC message. Frames that do not
        fit their DBC message are counted either way (`undecodable_frames`)."""
        check_bus_name(name)
        if name in self._buses:
            raise RigvalError(f"bus {name!r} declared twice")
        names = [attach(self, "dbc", fname, text) for fname, text in dbcs]
        meta = {k: str(v) for k, v in (config or {}).items()}
        meta["dbc"] = ",".join(names)
        meta["decoded"] = "true" if decode and names else "false"
        if names and not strict:
            meta[DBC_STRICT_KEY] = "false"  # absent: strict
        self.add_metadata(f"{BUS_METADATA_PREFIX}{name}", meta)

        def setup():
            if not self._raw_schema:
                self._raw_schema = self._w.add_schema(RAW_SCHEMA_NAME, "protobuf",
                                                      raw_schema_data())
            return self._w.add_channel(raw_topic(name), "protobuf", self._raw_schema,
                                       {"bus": name, "layer": "raw",
                                        "format_version": FORMAT_VERSION})

        bus = _Bus(name, self._guard(setup))
        bus.next_sequence = first_sequence
        self._buses[name] = bus
        if names:
            bus.db = db = load_dbc_texts(dbcs, strict=strict)
            bus.decode = decode
        if bus.decode:
            canon = canonical_names(db)
            for message in db.messages:
                schema = message_schema(f"rigval.decoded.{name}", message)
                meta = {"bus": name, "layer": "decoded", "dbc_message": message.name,
                        "frame_id": hex(message.frame_id)}
                for sig in message.signals:
                    meta[f"unit.{sig.name}"] = sig.unit or ""
                    if (message.name, sig.name) in canon:
                        meta[f"canonical.{sig.name}"] = canon[(message.name, sig.name)]
                    if sig.choices:
                        meta[f"choices.{sig.name}"] = ",".join(
                            f"{int(k)}={v}" for k, v in sig.choices.items())

                def add(schema=schema, meta=meta, message=message):
                    sid = self._w.add_schema(schema.full_name, "protobuf", schema.data)
                    return self._w.add_channel(decoded_topic(name, message.name), "protobuf",
                                               sid, meta)

                bus.decoded[message.name] = (self._guard(add), schema)

    def attach_file(self, fname: str, data: bytes, media_type: str) -> str:
        """Attach a file's content under its file name (no directories) and return that
        name: the same content of the same media type is attached once, a different one
        with the same name becomes `name-2.ext`, ... (`attachments.attach` attaches a file
        of a kind through this)."""
        name = Path(fname).name
        if name in self._attached and self._attached[name] != (data, media_type):
            stem, _, ext = name.rpartition(".")
            k = 2
            while (f"{stem}-{k}.{ext}" in self._attached
                   and self._attached[f"{stem}-{k}.{ext}"] != (data, media_type)):
                k += 1
            name = f"{stem}-{k}.{ext}"
        if name not in self._attached:
            self._attached[name] = (data, media_type)
            self.add_attachment(name, data, media_type)
        return name

    def add_metadata(self, name: str, data: Mapping[str, str]) -> None:
        self._guard(lambda: self._w.add_metadata(name, {k: str(v) for k, v in data.items()}))

    def add_session_metadata(self, data: Mapping[str, str],
                             files: SessionFiles | None = None) -> None:
        """The `session` metadata record (cycle, schedule, rig, operator, ...), with the
        session's own files attached (`files`: kind -> file name, content): the record then
        names each by `<kind>` = file name and `<kind>_attachment` = attachment name."""
        meta = dict(data)
        for kind, (fname, content) in (files or {}).items():
            meta[kind] = Path(fname).name
            meta[kind + ATTACHMENT_KEY_SUFFIX] = attach(self, kind, fname, content)
        self.add_metadata(SESSION_METADATA, meta)

    def add_attachment(self, name: str, data: bytes, media_type: str) -> None:
        self._guard(lambda: self._w.add_attachment(name, media_type, data, time.time_ns()))

    # -- frames ------------------------------------------------------------------------
    def write_frames(self, frames: RawFrames, first_sequence: Mapping[str, int] | None = None
                     ) -> None:
        """Write frames of any of the declared buses (frames.bus_names name each index)."""
        if len(frames) == 0:
            return
        names = frames.bus_names
        if len(names) == 1 or (frames.bus == frames.bus[0]).all():
            bus = names[int(frames.bus[0])]
            self.write_bus_frames(bus, frames, (first_sequence or {}).get(bus))
            return
        for index in np.unique(frames.bus):
            bus = names[int(index)]
            self.write_bus_frames(bus, frames.take(frames.bus == index),
                                  (first_sequence or {}).get(bus))

    def write_messages(self, bus: str, messages: Sequence[can.Message]) -> None:
        """Write python-can Messages received on `bus` (their timestamps: epoch seconds)."""
        if messages:
            self.write_bus_frames(bus, frames_from_messages(messages, bus))

    def write_bus_frames(self, bus: str, frames: RawFrames,
                         first_sequence: int | None = None) -> None:
        """Write a block of frames of one bus (every row, whatever its bus index says);
        `first_sequence` numbers its first frame (default: right after the previous block),
        so gaps mark frames lost upstream."""
        state = self._buses.get(bus)
        if state is None:
            raise RigvalError(f"{self.path}: frames for undeclared bus {bus!r}")
        n = len(frames)
        if n == 0:
            return
        seq = state.next_sequence if first_sequence is None else int(first_sequence)
        if frames.bus_names != [bus]:
            frames = replace(frames, bus=np.zeros(n, np.uint16), bus_names=[bus])
        payload = encode_block(frames, seq)
        ts = frames.timestamp_ns
        first = int(ts[0])

        self._guard(lambda: self._w.add_message(RAW_GROUP, state.raw_channel, first, payload,
                                                sequence=seq))
        state.tally.add_sequence(seq, n)
        state.tally.add(ts, frames.arbitration_id, frames.flags, frames.length)
        if state.db is not None:
            state.pending.append(frames)
            state.pending_frames += n
            if state.pending_frames >= DECODE_BATCH_FRAMES:
                self._decode_pending(state)
        state.next_sequence = seq + n
        state.frames += n
        self.frames_written += n
        lo, hi = int(ts.min()), int(ts.max())
        self.first_ns = lo if self.first_ns is None else min(self.first_ns, lo)
        self.last_ns = hi if self.last_ns is None else max(self.last_ns, hi)
        self.maybe_close_chunk()

    def maybe_close_chunk(self) -> None:
        """Close the open chunks if `chunk_s` passed since the last close."""
        if time.monotonic() - self._w.last_close_monotonic >= self.chunk_s:
            self.close_chunk()

    def undecodable_frames(self, bus: str) -> dict[str, int]:
        """DBC message -> frames of `bus` written so far that do not fit it
        (`signal_decoder.count_undecodable`); they are in the raw layer only or partly
        decoded."""
        state = self._buses[bus]
        self._decode_pending(state)
        return dict(state.undecodable)

    def _decode_pending(self, state: _Bus) -> None:
        """Decode the bus's pending blocks in one batch into the decoded layer (numpy calls
        cost per call, so batching 0.5 s of frames keeps the decoded layer cheap) and count
        the frames that do not fit their DBC message."""
        if not state.pending:
            return
        frames = state.pending[0] if len(state.pending) == 1 else RawFrames.concat(state.pending)
        state.pending, state.pending_frames = [], 0
        decoded = decode_frames(frames, state.db) if state.decode else None
        for name, n in count_undecodable(frames, state.db, decoded).items():
            state.undecodable[name] = state.undecodable.get(name, 0) + n
        if decoded is None:
            return

        def write():
            for name, dec in decoded.items():
                channel, schema = state.decoded[name]
                for rows, payload_rows in encode_pages(schema, dec):
                    self._w.add_messages(DECODED_GROUP, channel,
                                         dec.timestamp_ns[rows].astype(np.uint64),
                                         payload_rows)

        self._guard(write)

    def close_chunk(self) -> None:
        """Decode what is pending and write every open chunk to the file."""
        for state in self._buses.values():
            self._decode_pending(state)
        self._guard(self._w.close_chunks)

    def write_bus_stats(self, bus: str, stats: Mapping[str, object]) -> None:
        """The caller's statistics of a bus (lost_frames, reconnects, ...), stored at close
        in its `bus_stats.<bus>` record beside the writer's own tally (whose frames and
        error frames win: they count what the file holds)."""
        self._buses[bus].stats = {k: str(v) for k, v in stats.items()}

    def _write_stats(self) -> None:
        """One `bus_stats.<bus>` record per bus: the given stats, the writer's tally
        (`bus_tally.BusFigures.to_record`) and, where frames did not fit their DBC message,
        `undecodable_frames` and `undecodable.<message>`."""
        for name, state in self._buses.items():
            record = dict(state.stats)
            counts = self.undecodable_frames(name) if state.db is not None else {}
            if counts:
                record["undecodable_frames"] = str(sum(counts.values()))
                record.update({f"{UNDECODABLE_PREFIX}{m}": str(n) for m, n in counts.items()})
            record.update(state.tally.record())
            self.add_metadata(f"{BUS_STATS_PREFIX}{name}", record)

    def close(self) -> None:
        """Finish the file (summary, footer). After a write error, only close the handle."""
        if self._closed:
            return
        self._closed = True
        try:
            if not self._broken:
                self._write_stats()
                self._guard(self._w.finish)
        finally:
            with contextlib.suppress(OSError):
                self._file.close()

    def __enter__(self) -> "RecordingWriter":
        return self

    def __exit__(self, *exc) -> None:
        self.close()


def write_recording(path: str | Path, frames: RawFrames, *,
                    dbcs: Mapping[str, Sequence[tuple[str, str]]] | None = None,
                    metadata: Mapping[str, str] | None = None, decode: bool = True,
                    block_frames: int = 8192) -> None:
    """Write `frames` (all buses) to a new recording in blocks of `block_frames` per bus."""
    with RecordingWriter(path) as writer:
        if metadata:
            writer.add_session_metadata(metadata)
        for bus in frames.bus_names:
            writer.add_bus(bus, dbcs=(dbcs or {}).get(bus, ()), decode=decode)
        for index, bus in enumerate(frames.bus_names):
            rows = np.flatnonzero(frames.bus == index)
            for start in range(0, rows.size, block_frames):
                writer.write_bus_frames(bus, frames.take(rows[start:start + block_frames]))
