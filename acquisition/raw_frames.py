"""Raw CAN frames as columns of numpy arrays: the in-memory form of a recording's raw layer.

One row per frame. Readers return this, decoders and exporters consume it, so nothing
downstream builds a `can.Message` per frame.
"""

from collections.abc import Sequence
from dataclasses import Field, dataclass, field, fields, replace

import numpy as np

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
    length: uint8, data length in bytes; data: uint8 (N, W), zero padded, W = widest frame;
    bus: uint16 index into bus_names; device_timestamp_ns: int64 or None where the
    interface gave none (-1 marks a frame without one).

    Every field but `bus_names` is a per-row column, so `take` and `concat` keep any column
    added here; an optional one names in its field metadata the value `concat` fills in
    for parts without it.
    """

    timestamp_ns: np.ndarray
    arbitration_id: np.ndarray
    flags: np.ndarray
    dlc: np.ndarray
    length: np.ndarray
    data: np.ndarray
    bus: np.ndarray
    bus_names: list[str] = field(default_factory=list)
    device_timestamp_ns: np.ndarray | None = field(default=None, metadata={"missing": -1})

    def __len__(self) -> int:
        return int(self.timestamp_ns.shape[0])

    def take(self, rows: np.ndarray | slice) -> "RawFrames":
        """The frames at `rows` (index array, boolean mask or slice), every column kept."""
        columns = {f.name: None if (col := getattr(self, f.name)) is None else col[rows]
                   for f in _row_fields()}
        return replace(self, **columns, bus_names=list(self.bus_names))

    @classmethod
    def concat(cls, parts: Sequence["RawFrames"]) -> "RawFrames":
        """The rows of `parts` one after another, every column kept: data zero padded to the
        widest part, bus names merged in order of appearance (indices renumbered), and
        an optional column a part lacks filled with its `missing` value (-1 for
        device_timestamp_ns)."""
        if not parts:
            raise ValueError("RawFrames.concat needs at least one part")
        names = list(dict.fromkeys(name for part in parts for name in part.bus_names))
        columns = {}
        for f in _row_fields():
            cols = [getattr(part, f.name) for part in parts]
            present = [col for col in cols if col is not None]
            if not present:
                columns[f.name] = None
                continue
            if len(present) < len(cols):
                cols = [np.full(len(part), f.metadata["missing"], present[0].dtype)
                        if col is None else col for part, col in zip(parts, cols, strict=True)]
            if f.name == "bus" and any(part.bus_names != names for part in parts):
                cols = [np.array([names.index(n) for n in part.bus_names], np.uint16)[col]
                        for part, col in zip(parts, cols, strict=True)]
            if present[0].ndim == 2:  # data: pad every part to the widest
                width = max(col.shape[1] for col in cols)
                cols = [col if col.shape[1] == width else
                        np.pad(col, ((0, 0), (0, width - col.shape[1]))) for col in cols]
            columns[f.name] = np.concatenate(cols)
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
    """RawFrames' per-row columns: every field but `bus_names`."""
    return [f for f in fields(RawFrames) if f.name != "bus_names"]
