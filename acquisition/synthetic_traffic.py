"""Plausible rig traffic from rig.dbc for tests and benchmarks (not the virtual rig).

Every DBC message at its cycle time with slowly varying signals, encoded by cantools once
per distinct value set; a per-message rolling counter in the payload lets tests check that
no frame is lost or duplicated.
"""

import numpy as np
from cantools.database.can import Database

from rigval.acquisition.raw_frames import FD_DLC_TO_LEN, FLAG_BRS, FLAG_EXTENDED, FLAG_FD, RawFrames


def _dlc_of(length: int) -> int:
    return int(np.searchsorted(FD_DLC_TO_LEN, length))


def rig_frames(db: Database, duration_s: float, start_ns: int = 1_765_000_000_000_000_000,
               bus_names: tuple[str, ...] = ("can0",), seed: int = 0,
               speedup: float = 1.0) -> RawFrames:
    """Frames of every cyclic DBC message for `duration_s` (cycle times divided by `speedup`),
    one copy per bus, time-sorted. Signal values follow slow sinusoids within their range."""
    rng = np.random.default_rng(seed)
    parts = []
    width = max(m.length for m in db.messages)
    for b, _ in enumerate(bus_names):
        for message in db.messages:
            cycle_ns = int((message.cycle_time or 100) * 1e6 / speedup)
            n = int(duration_s * 1e9 // cycle_ns)
            if n == 0:
                continue
            t = start_ns + np.arange(n, dtype=np.int64) * cycle_ns
            t += rng.integers(0, max(cycle_ns // 20, 1), n)  # send jitter
            payload = np.zeros((n, width), np.uint8)
            payload[:, :message.length] = _encode_series(message, n, rng)
            flags = (FLAG_EXTENDED if message.is_extended_frame else 0) | (
                FLAG_FD | FLAG_BRS if message.is_fd else 0)
            parts.append(RawFrames.from_matrix(
                t, np.full(n, message.frame_id, np.uint32), np.full(n, flags, np.uint8),
                np.full(n, _dlc_of(message.length), np.uint8),
                np.full(n, message.length, np.uint8), payload, np.full(n, b, np.uint16),
                list(bus_names)))
    frames = RawFrames.concat(parts)
    return frames.take(np.argsort(frames.timestamp_ns, kind="stable"))


def _encode_series(message, n: int, rng) -> np.ndarray:
    """n payloads encoded by cantools: slow sinusoids plus a little noise, enums cycling."""
    mux = [s for s in message.signals if s.is_multiplexer]
    pages = sorted({i for s in message.signals for i in (s.multiplexer_ids or [])})
    t = np.arange(n) / max(n, 1)
    series = {}
    for s in message.signals:
        lo = s.minimum if s.minimum is not None else 0
        hi = s.maximum if s.maximum is not None else lo + 100
        if s.choices:
            keys = sorted(int(c) for c in s.choices)
            series[s.name] = [keys[(i // 50) % len(keys)] for i in range(n)]
        else:
            frac = 0.5 + 0.4 * np.sin(2 * np.pi * (t * 3 + rng.random()))
            frac += rng.normal(0, 0.002, n)
            raw = np.round((lo + (hi - lo) * np.clip(frac, 0, 1) - s.offset) / s.scale)
            series[s.name] = (raw * s.scale + s.offset).tolist()
    out = np.zeros((n, message.length), np.uint8)
    for i in range(n):
        page = pages[i % len(pages)] if mux else None
        values = {}
        for s in message.signals:
            if s.is_multiplexer:
                values[s.name] = page
            elif not s.multiplexer_ids or page in s.multiplexer_ids:
                values[s.name] = series[s.name][i]
        out[i] = np.frombuffer(message.encode(values, strict=False, padding=False), np.uint8)
    counters = [s for s in message.signals if s.name.endswith("Counter") and not s.multiplexer_ids
                and s.byte_order == "little_endian" and s.start % 8 == 0]
    for s in counters:  # a rolling counter per frame (the whole byte)
        out[:, s.start // 8] = (np.arange(n) % 256).astype(np.uint8)
    return out
