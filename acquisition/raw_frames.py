"""Raw CAN frames as columns of numpy arrays: the in-memory form of a recording's raw layer.

One row per frame. Readers return this, decoders and exporters consume it, so nothing
downstream builds a `can.Message` per frame.
"""

from collections.abc import Sequence
from dataclasses import Field, dataclass, field, fields, replace
from functools import cached_property

import numpy as np

from rigval.acquisition.payload_bytes import PAD_BYTES, copy_rows, packed_starts

# Bits of `RawFrames.flags`.
FLAG_EXTENDED = 0x01
FLAG_REMOTE = 0x02
FLAG_ERROR = 0x04
FLAG_FD = 0x08
FLAG_BRS = 0x10
FLAG_ESI = 0x20

# CAN FD: DLC code -> data length in bytes (ISO 11898-1).
FD_DLC_TO_LEN = np.array([0, 1, 2, 3, 4, 5, 6, 7, 8, 12, 16, 20, 24, 32, 48, 64], dtype=np.uint8)


@dataclass
class RawFrames:
    """Columns of N frames.

    timestamp_ns: int64, epoch nanoseconds (the file's one time base).
    arbitration_id: uint32; flags: uint8 bit set of FLAG_*; dlc: uint8 (the DLC code);
    length: uint8, data length in bytes; payload: uint8, one flat buffer the frames' bytes
    live in, frame i's at `payload[offset[i]:offset[i] + length[i]]` (rows share it, in any
    order; bytes no frame covers are allowed); offset: int64 per frame;
    bus: uint16 index into bus_names; device_timestamp_ns: int64 or None where the
    interface gave none (-1 marks a frame without one).

    A ragged payload keeps a frame's cost to its bytes: a CAN FD frame among classic ones
    makes no row 64 bytes wide. `data` gives the zero-padded (N, widest frame) matrix.
    Every field but `bus_names` and `payload` is a per-row column, so `take` and `concat`
    keep any column added here; an optional one names in its field metadata the value
    `concat` fills in for parts without it.
    """

    timestamp_ns: np.ndarray
    arbitration_id: np.ndarray
    flags: np.ndarray
    dlc: np.ndarray
    length: np.ndarray
    payload: np.ndarray
    offset: np.ndarray
    bus: np.ndarray
    bus_names: list[str] = field(default_factory=list)
    device_timestamp_ns: np.ndarray | None = field(default=None, metadata={"missing": -1})

    @classmethod
    def from_matrix(cls, timestamp_ns: np.ndarray, arbitration_id: np.ndarray,
                    flags: np.ndarray, dlc: np.ndarray, length: np.ndarray, data: np.ndarray,
                    bus: np.ndarray, bus_names: Sequence[str] = (),
                    device_timestamp_ns: np.ndarray | None = None) -> "RawFrames":
        """Frames whose bytes are the rows of an (N, W) zero-padded matrix (its first
        `length[i]` bytes each), which becomes the payload buffer (uncopied if contiguous)
        and `data` as given."""
        data = np.ascontiguousarray(data, np.uint8)
        n, width = data.shape
        if n and int(np.max(length)) > width:
            raise ValueError(f"a frame of {int(np.max(length))} bytes in a {width}-wide matrix")
        frames = cls(timestamp_ns, arbitration_id, flags, dlc, length, data.reshape(-1),
                     np.arange(n, dtype=np.int64) * width, bus, list(bus_names),
                     device_timestamp_ns)
        frames.__dict__["data"] = data  # the matrix asked for is the one given
        return frames

    def __len__(self) -> int:
        return int(self.timestamp_ns.shape[0])

    @cached_property
    def data(self) -> np.ndarray:
        """uint8 (N, W) payload matrix, zero padded, W = the widest frame (the matrix given
        to `from_matrix`)."""
        n = len(self)
        width = int(self.length.max()) if n else 0
        out = np.zeros((n, width), np.uint8)
        copy_rows(self.payload, self.offset, out.reshape(-1),
                  np.arange(n, dtype=np.int64) * width, self.length)
        return out

    def packed(self) -> np.ndarray:
        """Every frame's bytes one after another in row order (the raw layer's `data`
        column): a view of the payload when it is stored so, else one gather."""
        starts = packed_starts(self.length)
        total = int(starts[-1]) + int(self.length[-1]) if len(self) else 0
        base = int(self.offset[0]) if len(self) else 0
        if np.array_equal(self.offset - base, starts):
            return self.payload[base:base + total]
        out = np.empty(total, np.uint8)
        copy_rows(self.payload, self.offset, out, starts, self.length)
        return out

    def compact(self) -> "RawFrames":
        """These frames with a payload of their own bytes only, in row order (to send
        elsewhere without the rest of a shared buffer)."""
        return replace(self, payload=self.packed(), offset=packed_starts(self.length),
                       bus_names=list(self.bus_names))

    def take(self, rows: np.ndarray | slice) -> "RawFrames":
        """The frames at `rows` (index array, boolean mask or slice), every column kept;
        the payload buffer is shared, not copied."""
        columns = {f.name: None if (col := getattr(self, f.name)) is None else col[rows]
                   for f in _row_fields()}
        return replace(self, **columns, bus_names=list(self.bus_names))

    @classmethod
    def concat(cls, parts: Sequence["RawFrames"]) -> "RawFrames":
        """The rows of `parts` one after another, every column kept: bus names merged in
        order of appearance (indices renumbered), an optional column a part lacks filled
        with its `missing` value (-1 for device_timestamp_ns), and each part's bytes copied
        once (the span of its buffer its frames use, or its frames packed where that span
        is mostly other frames' bytes)."""
        if not parts:
            raise ValueError("RawFrames.concat needs at least one part")
        names = list(dict.fromkeys(name for part in parts for name in part.bus_names))
        columns = {}
        for f in _row_fields():
            cols = [getattr(part, f.name) for part in parts]
            present = [col for col in cols if col is not None]
            if not present or f.name == "offset":
                columns[f.name] = None
                continue
            if len(present) < len(cols):
                cols = [np.full(len(part), f.metadata["missing"], present[0].dtype)
                        if col is None else col for part, col in zip(parts, cols, strict=True)]
            if f.name == "bus" and any(part.bus_names != names for part in parts):
                cols = [np.array([names.index(n) for n in part.bus_names], np.uint16)[col]
                        for part, col in zip(parts, cols, strict=True)]
            columns[f.name] = np.concatenate(cols)
        columns["payload"], columns["offset"] = _joined_payloads(parts)
        return cls(**columns, bus_names=names)

    @property
    def is_extended(self) -> np.ndarray:
        return (self.flags & FLAG_EXTENDED) != 0

    @property
    def is_error(self) -> np.ndarray:
        return (self.flags & FLAG_ERROR) != 0

    @property
    def is_fd(self) -> np.ndarray:
        return (self.flags & FLAG_FD) != 0


def _row_fields() -> list[Field]:
    """RawFrames' per-row columns: every field but `bus_names` and `payload`."""
    return [f for f in fields(RawFrames) if f.name not in ("bus_names", "payload")]


def _joined_payloads(parts: Sequence[RawFrames]) -> tuple[np.ndarray, np.ndarray]:
    """One payload buffer (ending in PAD_BYTES zeros) and the offsets into it of the frames
    of `parts`, one after another. Parts sharing a buffer (rows taken from one chunk) copy
    the span of it their frames use once, unless that span is mostly other frames' bytes:
    those parts' frames are packed instead. Spans start at 8-byte boundaries, so aligned
    offsets stay aligned (the decoder's faster gather)."""
    shared: dict[int, list[int]] = {}
    for i, part in enumerate(parts):
        if len(part):
            shared.setdefault(id(part.payload), []).append(i)
    buffers: list[np.ndarray] = []
    offsets = [np.zeros(0, np.int64)] * len(parts)
    base = 0  # bytes in `buffers` so far, kept a multiple of 8

    def add(buffer: np.ndarray) -> None:
        nonlocal base
        buffers.append(buffer)
        base += buffer.size
        if base % 8:
            buffers.append(np.zeros(8 - base % 8, np.uint8))
            base += 8 - base % 8

    for members in shared.values():
        group = [parts[i] for i in members]
        lo = min(int(p.offset.min()) for p in group) // 8 * 8
        hi = max(int((p.offset + p.length).max()) for p in group)
        if hi - lo <= 2 * sum(int(p.length.sum(dtype=np.int64)) for p in group) + PAD_BYTES:
            for i, p in zip(members, group, strict=True):
                offsets[i] = p.offset - lo + base
            add(group[0].payload[lo:hi])
        else:
            for i, p in zip(members, group, strict=True):
                offsets[i] = packed_starts(p.length) + base
                add(p.packed())
    buffers.append(np.zeros(PAD_BYTES, np.uint8))
    return np.concatenate(buffers), np.concatenate(offsets)
