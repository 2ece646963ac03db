"""The rig's CAN traffic: every rig.dbc message at its cycle time, sampled from the plant
with sensor noise (`sensors`), DBC quantisation (cantools' rules, vectorised), the logger's
clock (offset + drift), send jitter, error frames and lost frames. Deterministic per seed.

The traffic streams: `Traffic.windows` generates it window by window of rig time, each
window's frames computed and encoded at once per message (numpy, no per-frame Python),
sampling the streaming plant (`Plant.chunks`) through a sliding buffer of its rows.
Every random quantity has its own stream per message (`_stream`), drawn in frame order, so
a frame's draws do not depend on the window size: windows of any length give the same
frames as the whole session at once.
"""

import math
from collections.abc import Iterator
from dataclasses import dataclass
from functools import cached_property

import numpy as np
import pandas as pd
from cantools.database.can import Database
from cantools.database.can import Message as DbcMessage

from rigval.acquisition.raw_frames import (
    FD_DLC_TO_LEN,
    FLAG_BRS,
    FLAG_ERROR,
    FLAG_EXTENDED,
    FLAG_FD,
    RawFrames,
)
from rigval.acquisition.virtual_rig.config import RigConfig
from rigval.acquisition.virtual_rig.encode import encode_columns
from rigval.acquisition.virtual_rig.plant import Plant
from rigval.acquisition.virtual_rig.sensors import measured_columns, physical_values
from rigval.base.errors import RigvalError

WINDOW_S = 30.0  # rig seconds generated at once: memory is a window of frames (live: a few)
# The send jitter is Gaussian, cut at 6 sigma (P = 2e-9 per frame): a frame's time lies
# within that bound of its nominal time, so a window knows which frames can reach it.
JITTER_BOUND_SIGMA = 6.0
EDGE_MARGIN_S = 1e-6  # float and nanosecond rounding at a window edge
PLANT_MARGIN_S = 1.0  # plant rows kept past a window's sample times (float rounding)
ERROR_SLOT_S = 1.0  # error frames: a Poisson count per slot of rig time, then their times
# random streams, spawn keys (message key, quantity); error frames have their own key
PHASE, JITTER, LOST, NOISE = 0, 1, 2, 3
ERROR_KEY = 1 << 32
ERROR_COUNTS, ERROR_TIMES = 0, 1
LOST_COUNT_BLOCK = 1 << 20  # frames per draw when counting the lost frames up front


def rig_duration_s(plant: Plant, config: RigConfig) -> float:
    """Rig-clock length of a whole session: pre-roll, the cycle, post-roll, with drift."""
    true_s = config.clock_offset_s + plant.cycle.duration_s + config.post_roll_s
    return true_s * (1.0 + config.clock_drift_ppm * 1e-6)


def _true_time_s(rig_s: np.ndarray | float, config: RigConfig) -> np.ndarray | float:
    """The simulator's (true) time of a rig-clock time: the clock's drift and offset undone."""
    return rig_s / (1.0 + config.clock_drift_ppm * 1e-6) - config.clock_offset_s


class _PlantRows:
    """The plant rows the traffic samples next, a sliding buffer over the streaming plant:
    `cover` pulls chunks until the rows reach past a window's last sample time and drops
    those that no later window can sample (windows only move forward in time)."""

    def __init__(self, chunks: Iterator[pd.DataFrame], config: RigConfig):
        self.chunks, self.config = chunks, config
        self.columns: dict[str, np.ndarray] = {}
        self.exhausted = False

    def cover(self, lo_rig_s: float, hi_rig_s: float) -> None:
        """Hold the rows sampled between rig times lo_rig_s and hi_rig_s, and all after
        them: from the last row at or before that true time (and PLANT_MARGIN_S earlier),
        through the first row at or after it (or the plant's end)."""
        lo_s = _true_time_s(lo_rig_s, self.config) - PLANT_MARGIN_S
        hi_s = _true_time_s(hi_rig_s, self.config) + PLANT_MARGIN_S
        if self.columns:
            grid = self.columns["time_s"]
            drop = max(int(np.searchsorted(grid, lo_s, side="right")) - 1, 0)
            if drop:
                self.columns = {c: v[drop:] for c, v in self.columns.items()}
        parts = [self.columns] if self.columns else []
        last_s = self.columns["time_s"][-1] if self.columns else -math.inf
        while not self.exhausted and last_s < hi_s:
            chunk = next(self.chunks, None)
            if chunk is None:
                self.exhausted = True
            elif len(chunk):
                parts.append({c: chunk[c].to_numpy() for c in chunk.columns})
                last_s = parts[-1]["time_s"][-1]
        if len(parts) > 1:
            self.columns = {c: np.concatenate([p[c] for p in parts]) for c in parts[0]}
        elif parts:
            self.columns = parts[0]


def _stream(seed: int, *key: int) -> np.random.Generator:
    """The independent random stream `key` of a seed (a SeedSequence spawn key)."""
    return np.random.Generator(np.random.PCG64(np.random.SeedSequence(seed, spawn_key=key)))


@dataclass
class _Rows:
    """Generated frames with their place in the session's order: (time, part, index)."""

    part: np.ndarray
    index: np.ndarray
    frames: RawFrames

    @staticmethod
    def concat(rows: list["_Rows"]) -> "_Rows":
        return _Rows(np.concatenate([r.part for r in rows]),
                     np.concatenate([r.index for r in rows]),
                     RawFrames.concat([r.frames for r in rows]))

    def take(self, rows: np.ndarray) -> "_Rows":
        return _Rows(self.part[rows], self.index[rows], self.frames.take(rows))


class _MessageSource:
    """One cyclic message's frames, generated in frame order batch by batch; its phase,
    send jitter, lost-frame draw and each measured quantity's noise have their own stream,
    and its rolling counters and multiplexer pages count frames across batches."""

    def __init__(self, message: DbcMessage, part: int, bus: int, traffic: "Traffic",
                 plant_rows: _PlantRows | None):
        self.message, self.part, self.bus, self.traffic = message, part, bus, traffic
        self.plant_rows = plant_rows  # None: a source that only counts (Traffic.stats)
        config = traffic.config
        key = message.frame_id | (int(message.is_extended_frame) << 31)
        self.seed_key = (config.seed, key)
        self.cycle_s = message.cycle_time / 1000.0
        self.phase_s = float(_stream(config.seed, key, PHASE).uniform(0.0, self.cycle_s))
        total_s = traffic.duration_s
        self.n = (int(np.floor((total_s - self.phase_s) / self.cycle_s)) + 1
                  if total_s > self.phase_s else 0)
        self.jitter = _stream(config.seed, key, JITTER)
        self.lost = _stream(config.seed, key, LOST)
        self.noise = [_stream(config.seed, key, NOISE + i)
                      for i in range(len(measured_columns(message.name)))]
        self.flags = (FLAG_EXTENDED if message.is_extended_frame else 0) | (
            FLAG_FD | FLAG_BRS if message.is_fd else 0)
        self.next = 0

    def lost_frames(self) -> int:
        """How many of the session's frames the bus loses (a fresh copy of the lost stream)."""
        rng, p = _stream(*self.seed_key, LOST), self.traffic.config.lost_frame_probability
        return sum(int(np.count_nonzero(rng.random(min(LOST_COUNT_BLOCK, self.n - lo)) < p))
                   for lo in range(0, self.n, LOST_COUNT_BLOCK))

    def until(self, horizon_s: float) -> _Rows | None:
        """The frames not generated yet whose nominal time is <= horizon_s (lost ones out)."""
        end = self.n if math.isinf(horizon_s) else min(
            self.n, max(int(np.floor((horizon_s - self.phase_s) / self.cycle_s)) + 1, 0))
        if end <= self.next:
            return None
        k = np.arange(self.next, end)
        self.next = end
        config, traffic = self.traffic.config, self.traffic
        bound = JITTER_BOUND_SIGMA * config.send_jitter_s
        jitter = np.clip(self.jitter.normal(0.0, config.send_jitter_s, k.size), -bound, bound)
        tau = np.clip(self.phase_s + k * self.cycle_s + jitter, 0.0, None)
        t_true = _true_time_s(tau, config)
        physical = physical_values(self.message, traffic.plant, self.plant_rows.columns,
                                    config, t_true, k, self.noise)
        payload = encode_columns(self.message, physical, k.size)
        keep = ~(self.lost.random(k.size) < config.lost_frame_probability)
        n = int(keep.sum())
        length = self.message.length
        frames = RawFrames.from_matrix(
            timestamp_ns=traffic.start_ns + np.round(tau[keep] * 1e9).astype(np.int64),
            arbitration_id=np.full(n, self.message.frame_id, np.uint32),
            flags=np.full(n, self.flags, np.uint8),
            dlc=np.full(n, np.searchsorted(FD_DLC_TO_LEN, length), np.uint8),
            length=np.full(n, length, np.uint8), data=payload[keep],
            bus=np.full(n, self.bus, np.uint16), bus_names=traffic.bus_names)
        return _Rows(np.full(n, self.part), k[keep], frames)


class _ErrorSource:
    """Bus error frames, a Poisson process of `error_frames_per_s`: a count per slot of
    ERROR_SLOT_S rig seconds (all drawn up front: they are the stats) and their times
    within the slot, drawn slot after slot; dealt to the buses in turn."""

    def __init__(self, part: int, traffic: "Traffic"):
        self.part, self.traffic = part, traffic
        config, total_s = traffic.config, traffic.duration_s
        n_slots = max(math.ceil(total_s / ERROR_SLOT_S), 0)
        self.slot_start_s = np.arange(n_slots) * ERROR_SLOT_S
        self.slot_s = np.minimum(total_s - self.slot_start_s, ERROR_SLOT_S)
        self.counts = _stream(config.seed, ERROR_KEY, ERROR_COUNTS).poisson(
            config.error_frames_per_s * self.slot_s)
        self.times = _stream(config.seed, ERROR_KEY, ERROR_TIMES)
        self.next_slot = 0
        self.next_index = 0

    def until(self, horizon_s: float) -> _Rows | None:
        """The error frames of the slots not generated yet that start before horizon_s."""
        end = int(np.searchsorted(self.slot_start_s, horizon_s, side="left"))
        slots = np.arange(self.next_slot, max(end, self.next_slot))
        self.next_slot = max(end, self.next_slot)
        counts = self.counts[slots]
        n = int(counts.sum())
        if n == 0:
            return None
        u = self.times.random(n)
        tau = np.sort(np.repeat(self.slot_start_s[slots], counts)
                      + u * np.repeat(self.slot_s[slots], counts))
        index = np.arange(self.next_index, self.next_index + n)
        self.next_index += n
        traffic = self.traffic
        frames = RawFrames.from_matrix(
            timestamp_ns=traffic.start_ns + np.round(tau * 1e9).astype(np.int64),
            arbitration_id=np.zeros(n, np.uint32), flags=np.full(n, FLAG_ERROR, np.uint8),
            dlc=np.zeros(n, np.uint8), length=np.zeros(n, np.uint8),
            data=np.zeros((n, 0), np.uint8),
            bus=(index % len(traffic.bus_names)).astype(np.uint16),
            bus_names=traffic.bus_names)
        return _Rows(np.full(n, self.part), index, frames)


class Traffic:
    """A session's frames (time-sorted, rig clock) and what the rig did to them (`stats`:
    frames, error_frames, lost_frames - counted up front, without generating the frames).

    `windows` streams them (and the plant); `frames` is the whole session at once (short
    runs, tests)."""

    def __init__(self, plant: Plant, db: Database, config: RigConfig, start_ns: int,
                 duration_s: float, bus_name: str):
        self.plant, self.config = plant, config
        self.start_ns, self.duration_s = int(start_ns), float(duration_s)
        self.messages = [m for m in sorted(db.messages, key=lambda m: m.frame_id)
                         if m.cycle_time]
        unknown = sorted(set(config.message_buses) - {m.name for m in db.messages})
        if unknown:
            raise RigvalError(f"message_buses: no message {unknown[0]!r} in the DBC")
        self.bus_names = (config.bus_names([m.name for m in self.messages])
                          if config.message_buses else [bus_name])
        sources = self._sources(None)
        errors = int(sources[-1].counts.sum())
        lost = sum(s.lost_frames() for s in sources[:-1])
        sent = sum(s.n for s in sources[:-1])
        self.stats = {"frames": sent - lost + errors, "error_frames": errors,
                      "lost_frames": lost}

    def _sources(self, plant_rows: _PlantRows | None) -> list:
        """Fresh generators of every message's frames (in frame-id order, sampling
        `plant_rows`), then the errors."""
        buses = [self.bus_names.index(self.config.bus_of(m.name))
                 if self.config.message_buses else 0 for m in self.messages]
        return [*(_MessageSource(m, i, b, self, plant_rows) for i, (m, b) in
                  enumerate(zip(self.messages, buses, strict=True))),
                _ErrorSource(len(self.messages), self)]

    def windows(self, window_s: float = WINDOW_S) -> Iterator[RawFrames]:
        """The frames in windows of `window_s` rig seconds, lazily, each time-sorted (ties:
        by message, then frame); empty windows are skipped. Frames whose jitter carries
        them past a window's edge are held back for the next one, so the windows joined
        are the whole session's frames whatever the window size."""
        if not (math.isfinite(window_s) and window_s > 0):
            raise RigvalError(f"traffic window must be > 0 s, got {window_s}")
        plant_rows = _PlantRows(self.plant.chunks(), self.config)
        sources = self._sources(plant_rows)
        reach_s = JITTER_BOUND_SIGMA * self.config.send_jitter_s + EDGE_MARGIN_S
        last_s = self.duration_s + reach_s
        held: list[_Rows] = []
        w = 1
        done_s = -math.inf  # every frame of nominal time <= done_s is generated
        while True:
            edge_s = w * window_s
            final = edge_s > last_s
            horizon_s = math.inf if final else edge_s + reach_s
            # the plant rows this window's frames sample: their send times lie within
            # reach_s of nominal times in (done_s, horizon_s], and none is after the session
            plant_rows.cover(done_s - reach_s, min(horizon_s, self.duration_s) + reach_s)
            done_s = horizon_s
            rows = held + [r for s in sources if (r := s.until(horizon_s)) is not None]
            if rows:
                merged = _Rows.concat(rows)
                ts = merged.frames.timestamp_ns
                order = np.lexsort((merged.index, merged.part, ts))
                cut = (order.size if final else int(np.searchsorted(
                    ts[order], self.start_ns + round(edge_s * 1e9), side="left")))
                held = [merged.take(order[cut:])] if cut < order.size else []
                if cut:  # bytes in time order too: a block of the window is a view of them
                    yield merged.frames.take(order[:cut]).compact()
            if final:
                return
            w += 1

    @cached_property
    def frames(self) -> RawFrames:
        """Every frame of the session in one RawFrames (memory grows with the session)."""
        parts = list(self.windows())
        return RawFrames.concat(parts) if parts else self._empty()

    def _empty(self) -> RawFrames:
        return RawFrames.from_matrix(np.zeros(0, np.int64), np.zeros(0, np.uint32),
                                     np.zeros(0, np.uint8), np.zeros(0, np.uint8),
                                     np.zeros(0, np.uint8), np.zeros((0, 0), np.uint8),
                                     np.zeros(0, np.uint16), list(self.bus_names))


def generate_traffic(plant: Plant, db: Database, config: RigConfig, start_ns: int,
                     duration_s: float | None = None, bus_name: str = "rig") -> Traffic:
    """The traffic of every cyclic message of `db` over `duration_s` of rig clock from
    start_ns, each on its bus (`config.message_buses`; without one, all on `bus_name`)."""
    total_s = rig_duration_s(plant, config) if duration_s is None else float(duration_s)
    return Traffic(plant, db, config, start_ns, total_s, bus_name)
