"""Live view while logging: decoded signals streamed to a Rerun viewer and/or tee'd to an .rrd.

`RerunLiveSink.push(frames)` only puts the block on a bounded queue and never waits: when the
viewer falls behind, blocks are DROPPED (counted in `dropped_blocks`), never reception slowed;
the MCAP recording stays the lossless record. A background thread coalesces queued blocks,
decodes them vectorised per message ID (rigval.acquisition.signal_decoder), thins each
signal to at most `max_rate_hz` and logs it column-wise (`send_columns`) on the `time`
timeline, in seconds from the first frame, like report.rrd.
"""

import os
import queue
import threading
import time
import uuid
from collections.abc import Mapping
from pathlib import Path

import numpy as np

from rigval.acquisition.raw_frames import RawFrames
from rigval.acquisition.signal_decoder import decode_frames
from rigval.acquisition.signal_map import SignalMap, SignalSource, resolve_signals
from rigval.base.errors import RigvalError

APPLICATION_ID = "rigval_live"
TIMELINE = "time"
ENTITY_PREFIX = "live"
_STOP = object()


class RerunLiveSink:
    """Decoded-signal live view fed by raw frame blocks (see the module docstring).

    dbc: a cantools Database for every bus, or {bus name: Database}.
    signal_map: a SignalMap naming (and converting) canonical signals beyond the DBC's
        CanonicalName attributes (rigval.acquisition.signal_map.resolve_signals); signals
        without a canonical name are logged as live/dbc/<Message>/<Signal> only when
        `unmapped=True`.
    spawn: start a viewer and stream to it; rrd_path: also (or only) save to this file;
    connect: stream to a running viewer/server at this gRPC URL instead of spawning one.
    """

    def __init__(
        self,
        dbc,
        *,
        signal_map: SignalMap | None = None,
        spawn: bool = False,
        rrd_path: str | Path | None = None,
        connect: str | None = None,
        max_queue_blocks: int = 64,
        max_rate_hz: float = 50.0,
        flush_period_s: float = 0.5,
        window_s: float = 60.0,
        unmapped: bool = False,
    ) -> None:
        import rerun as rr

        if not (spawn or rrd_path or connect):
            raise ValueError("RerunLiveSink needs a target: spawn=True, rrd_path or connect")
        if spawn and not (os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")):
            # a viewer that cannot start would leave the gRPC sink buffering forever
            raise RigvalError(
                "no display (DISPLAY/WAYLAND_DISPLAY unset) to start the Rerun viewer: tee to a "
                "file (FILE.rrd) or stream to a viewer elsewhere (rerun+http://HOST:9876/proxy)"
            )
        self._dbcs = dict(dbc) if isinstance(dbc, Mapping) else {None: dbc}
        self._sources: dict[tuple[str, str], SignalSource] = {}
        for sources in resolve_signals(self._dbcs, signal_map).values():
            self._sources.update(sources)
        self._unmapped = unmapped
        self._min_step_s = 1.0 / max_rate_hz
        self._flush_period_s = flush_period_s
        self._queue: queue.Queue = queue.Queue(maxsize=max_queue_blocks)
        self._t0_ns: int | None = None
        self._last_slot: dict[str, float] = {}
        self.pushed_blocks = 0
        self.dropped_blocks = 0
        self.logged_samples = 0
        self.errors: list[str] = []

        self._rec = rr.RecordingStream(APPLICATION_ID, recording_id=str(uuid.uuid4()))
        bp = self.blueprint(sorted({s.canonical for s in self._sources.values()}), window_s)
        sinks = []
        if spawn:
            self._rec.spawn(connect=False)
            sinks.append(rr.GrpcSink())
        elif connect:
            sinks.append(rr.GrpcSink(connect))
        if rrd_path is not None:
            sinks.append(rr.FileSink(str(rrd_path)))
        self._rec.set_sinks(*sinks)
        self._rec.send_blueprint(bp)
        self._thread = threading.Thread(target=self._run, name="rigval-live-view", daemon=True)
        self._thread.start()

    @staticmethod
    def blueprint(canonical: list[str], window_s: float):
        """One scrolling plot per canonical signal (the last `window_s` seconds)."""
        import rerun.blueprint as rrb

        window = rrb.VisibleTimeRange(
            TIMELINE,
            start=rrb.TimeRangeBoundary.cursor_relative(seconds=-window_s),
            end=rrb.TimeRangeBoundary.cursor_relative(),
        )
        views = [
            rrb.TimeSeriesView(origin=f"/{ENTITY_PREFIX}/{name}", name=name, time_ranges=[window])
            for name in canonical
        ]
        return rrb.Blueprint(
            rrb.Grid(*views) if views else rrb.TimeSeriesView(origin=f"/{ENTITY_PREFIX}"),
            collapse_panels=True,
        )

    def push(self, frames: RawFrames) -> bool:
        """Queue one block for the view; never blocks. False when it was dropped (queue full)."""
        if len(frames) == 0:
            return True
        try:
            self._queue.put_nowait(frames)
        except queue.Full:
            self.dropped_blocks += 1
            return False
        self.pushed_blocks += 1
        return True

    def close(self, timeout_s: float = 5.0) -> None:
        """Log what is queued, then flush and close the viewer/file sinks."""
        deadline = time.monotonic() + timeout_s
        while self._thread.is_alive():
            try:
                self._queue.put(_STOP, timeout=0.1)
                break
            except queue.Full:
                if time.monotonic() > deadline:
                    break
        self._thread.join(max(0.0, deadline - time.monotonic()))
        self._rec.flush(timeout_sec=max(0.1, deadline - time.monotonic()))
        self._rec.disconnect()

    def __enter__(self) -> "RerunLiveSink":
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    # --- background thread -------------------------------------------------------------
    def _run(self) -> None:
        stop = False
        while not stop:
            blocks = [self._queue.get()]
            time.sleep(self._flush_period_s)  # let blocks accumulate: fewer, larger sends
            while True:
                try:
                    blocks.append(self._queue.get_nowait())
                except queue.Empty:
                    break
            if any(b is _STOP for b in blocks):
                stop = True
                blocks = [b for b in blocks if b is not _STOP]
            try:
                self._log_blocks(blocks)
            except Exception as exc:  # the live view must never take the logger down
                self.errors.append(f"{type(exc).__name__}: {exc}")

    def _log_blocks(self, blocks: list[RawFrames]) -> None:
        if not blocks:
            return
        if self._t0_ns is None:
            self._t0_ns = int(min(int(b.timestamp_ns.min()) for b in blocks))
        series: dict[str, list[tuple[np.ndarray, np.ndarray]]] = {}
        for frames in _merge_by_bus(blocks):
            for bus in frames.bus_names or [None]:
                db = self._dbcs.get(bus, self._dbcs.get(None))
                if db is None:
                    continue
                decoded = decode_frames(frames, db, bus=bus if len(frames.bus_names) > 1 else None)
                for message, m in decoded.items():
                    t_s = (m.timestamp_ns - self._t0_ns) / 1e9
                    for signal in m.values:
                        source = self._sources.get((message, signal))
                        if source is None and not self._unmapped:
                            continue
                        y = m.floats(signal)
                        ok = np.isfinite(y)
                        if source is None:
                            entity, values = f"{ENTITY_PREFIX}/dbc/{message}/{signal}", y[ok]
                        else:
                            entity = f"{ENTITY_PREFIX}/{source.canonical}"
                            values = source.apply(y[ok])
                        series.setdefault(entity, []).append((t_s[ok], values))
        for entity, parts in series.items():
            t_s = np.concatenate([p[0] for p in parts])
            y = np.concatenate([p[1] for p in parts])
            order = np.argsort(t_s, kind="stable")
            t_s, y = self._thin(entity, t_s[order], y[order])
            if t_s.size:
                self._send(entity, t_s, y)

    def _thin(self, entity: str, t_s: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Keep the first sample of each 1/max_rate_hz slot of the timeline not yet sent."""
        slot = np.floor(t_s / self._min_step_s)
        first = np.concatenate([[True], slot[1:] != slot[:-1]]) & (
            slot > self._last_slot.get(entity, -np.inf)
        )
        if first.any():
            self._last_slot[entity] = float(slot[first][-1])
        return t_s[first], y[first]

    def _send(self, entity: str, t_s: np.ndarray, y: np.ndarray) -> None:
        import rerun as rr

        self._rec.send_columns(
            entity,
            indexes=[rr.TimeColumn(TIMELINE, duration=t_s)],
            columns=rr.Scalars.columns(scalars=y),
        )
        self.logged_samples += int(t_s.size)


def _merge_by_bus(blocks: list[RawFrames]) -> list[RawFrames]:
    """Concatenate blocks that share one bus list: one vectorised decode per flush, not per block."""
    groups: dict[tuple[str, ...], list[RawFrames]] = {}
    for b in blocks:
        groups.setdefault(tuple(b.bus_names), []).append(b)
    return [group[0] if len(group) == 1 else RawFrames.concat(group) for group in groups.values()]
