"""Estimated bus time of CAN frames and the bus load of a recording, on its own timeline.

Frame lengths follow ISO 11898-1 frame formats without bit stuffing (a lower bound; stuffing
adds up to ~20 %): classic base frame 47 + 8*n bits, extended 67 + 8*n (incl. 3-bit
interframe space). For CAN FD with bit-rate switch the data phase (data, CRC 17/21 bits,
stuff count, ~8 control bits) runs at the data bit rate, the rest at the nominal rate.
"""

from collections.abc import Mapping

import numpy as np

from rigval.acquisition.raw_frames import FLAG_BRS, FLAG_EXTENDED, FLAG_FD, FLAG_REMOTE

# Session metadata key: the traffic was sent X times faster than real time (virtual rig,
# replay); `rigval log --meta speed=X` says so for a sender in another process.
SPEED_KEY = "speed"


def bus_seconds(flags: np.ndarray, length: np.ndarray, bitrate: int,
                data_bitrate: int | None = None, counts: np.ndarray | None = None) -> float:
    """Total seconds the frames occupy the bus (`counts`: each row stands for that many)."""
    if not bitrate or flags.size == 0:
        return 0.0
    n_bits = np.where(flags & FLAG_REMOTE, 0, length.astype(np.float64) * 8)
    ext = (flags & FLAG_EXTENDED) != 0
    fd = (flags & FLAG_FD) != 0
    classic = np.where(ext, 67.0, 47.0) + n_bits
    crc = np.where(length > 16, 21.0, 17.0)
    fd_nominal = np.where(ext, 48.0, 29.0)  # arbitration, control up to BRS, ACK, EOF, IFS
    fd_data = n_bits + crc + 4.0 + 8.0  # data, CRC, stuff count, ESI/DLC/delimiters
    data_rate = np.where((flags & FLAG_BRS) != 0, float(data_bitrate or bitrate), float(bitrate))
    fd_time = fd_nominal / bitrate + fd_data / data_rate
    seconds = np.where(fd, fd_time, classic / bitrate)
    return float(seconds.sum() if counts is None else (seconds * counts).sum())


def load_bitrates(config: Mapping[str, str], session: Mapping[str, str]
                  ) -> tuple[tuple[int, int | None] | None, str]:
    """((bit rate, data bit rate or None), "") to rate a recorded bus's load with, or (None,
    why not). `config` is the bus's `bus.<name>` record, `session` the session record:
    traffic sent faster or slower than real time gives no real bus's load."""
    bitrate = config.get("bitrate", "")
    if not bitrate.isdigit() or int(bitrate) == 0:
        return None, "bit rate unknown"
    speed = session.get(SPEED_KEY, "1")
    try:
        scale = float(speed)
    except ValueError:
        return None, f"session {SPEED_KEY}={speed!r} is not a number"
    if scale != 1.0:
        return None, f"traffic sent at x{scale:g} real time"
    data_bitrate = config.get("data_bitrate", "")
    return (int(bitrate), int(data_bitrate) if data_bitrate.isdigit() else None), ""
