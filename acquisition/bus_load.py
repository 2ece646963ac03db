"""Estimated bus time of CAN frames, for the logger's bus-load figure.

Frame lengths follow ISO 11898-1 frame formats without bit stuffing (a lower bound; stuffing
adds up to ~20 %): classic base frame 47 + 8*n bits, extended 67 + 8*n (incl. 3-bit
interframe space). For CAN FD with bit-rate switch the data phase (data, CRC 17/21 bits,
stuff count, ~8 control bits) runs at the data bit rate, the rest at the nominal rate.
"""

import numpy as np

from rigval.acquisition.raw_frames import FLAG_BRS, FLAG_EXTENDED, FLAG_FD, FLAG_REMOTE


def bus_seconds(flags: np.ndarray, length: np.ndarray, bitrate: int,
                data_bitrate: int | None = None) -> float:
    """Total seconds the frames occupy the bus."""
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
    return float(seconds.sum())
