"""Raw CAN frames as columns of numpy arrays: the in-memory form of a recording's raw layer.

One row per frame. Readers return this, decoders and exporters consume it, so nothing
downstream builds a `can.Message` per frame.
"""

from dataclasses import dataclass, field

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
    """

    timestamp_ns: np.ndarray
    arbitration_id: np.ndarray
    flags: np.ndarray
    dlc: np.ndarray
    length: np.ndarray
    data: np.ndarray
    bus: np.ndarray
    bus_names: list[str] = field(default_factory=list)
    device_timestamp_ns: np.ndarray | None = None

    def __len__(self) -> int:
        return int(self.timestamp_ns.shape[0])

    @property
    def is_extended(self) -> np.ndarray:
        return (self.flags & FLAG_EXTENDED) != 0

    @property
    def is_error(self) -> np.ndarray:
        return (self.flags & FLAG_ERROR) != 0

    @property
    def is_fd(self) -> np.ndarray:
        return (self.flags & FLAG_FD) != 0
