"""A virtual-rig session: plant + traffic for a cycle/schedule, its metadata, and the
direct path that records it into an MCAP file without a bus (fixtures, tests).

The direct path is deterministic: with the same arguments and seed the file is
byte-identical (no wall clock, no host name; chunks close by size, never by time).
"""

import math
from dataclasses import dataclass
from datetime import UTC, datetime
from pathlib import Path

import numpy as np

import rigval
from rigval.acquisition.dbc import load_dbc_text, read_dbc_text, rig_dbc_path
from rigval.acquisition.recording_writer import RecordingWriter
from rigval.acquisition.virtual_rig.config import RigConfig
from rigval.acquisition.virtual_rig.plant import Plant, run_plant
from rigval.acquisition.virtual_rig.traffic import Traffic, generate_traffic
from rigval.base.errors import RigvalError
from rigval.sims.input_files import input_files

BUS_NAME = "rig"
# The rig bus: CAN FD (PSU_Status is a 64-byte FD frame), 500 kbit/s arbitration, 2 Mbit/s data.
BUS_CONFIG = {"interface": "virtual-rig", "channel": "direct", "bitrate": "500000",
              "fd": "true", "data_bitrate": "2000000"}
FIXTURE_START_NS = 1_767_261_600_000_000_000  # 2026-01-01T10:00:00Z: fixtures' fixed start


@dataclass
class RigRun:
    """A computed session: the plant, the traffic and the DBC it was encoded with."""

    plant: Plant
    traffic: Traffic
    config: RigConfig
    dbc_name: str
    dbc_text: str
    files: dict[str, tuple[str, bytes]]  # the user's cycle/vehicle/schedule files, to attach


def build_run(cycle, schedule="general", vehicle=None, config: RigConfig | None = None,
              start_ns: int = FIXTURE_START_NS, duration_s: float | None = None,
              dbc: str | Path | None = None) -> RigRun:
    """Run the plant and generate the whole session's traffic (fast: vectorised)."""
    config = config or RigConfig()
    if duration_s is not None and not (math.isfinite(duration_s) and duration_s > 0):
        raise RigvalError(f"duration must be > 0 s, got {duration_s}")
    path = Path(dbc) if dbc else rig_dbc_path()
    text = read_dbc_text(path)
    db = load_dbc_text(text, str(path))
    plant = run_plant(cycle, schedule, vehicle, config)
    traffic = generate_traffic(plant, db, config, start_ns, duration_s, BUS_NAME)
    files = input_files({"cycle": cycle, "vehicle": vehicle, "schedule": schedule})
    return RigRun(plant, traffic, config, path.name, text, files)


def session_metadata(run: RigRun) -> dict[str, str]:
    """The `session` record: what the analysis reads (cycle, schedule, vehicle: names; the
    writer sets those of `run.files` to the attached files) and how the rig was set up
    (seed, clock, faults), with the rig's ground truth of its faults."""
    plant, traffic, config = run.plant, run.traffic, run.config
    start = datetime.fromtimestamp(traffic.start_ns / 1e9, UTC)
    meta = {
        "cycle": plant.cycle.name,
        "schedule": plant.schedule.name,
        "vehicle": plant.vehicle.name,
        "rig": "virtual",
        "test": f"virtual rig, {plant.cycle.name}, {plant.schedule.name} schedule",
        "seed": str(config.seed),
        "start_time": start.isoformat(timespec="microseconds"),
        "rigval_version": rigval.__version__,
        "duration_s": repr(round(traffic.duration_s, 6)),
        "rig_frames_sent": str(traffic.stats["frames"] + traffic.stats["lost_frames"]),
        "rig_error_frames": str(traffic.stats["error_frames"]),
        "rig_lost_frames": str(traffic.stats["lost_frames"]),
        "soc0_pct": repr(config.soc0_pct),
    }
    meta.update(config.to_metadata())
    return meta


class _FixedTimeWriter(RecordingWriter):
    """A RecordingWriter whose attachments carry a given time instead of the wall clock."""

    def __init__(self, path, attachment_time_ns: int, **kwargs):
        self._attachment_time_ns = attachment_time_ns
        super().__init__(path, **kwargs)

    def add_attachment(self, name: str, data: bytes, media_type: str) -> None:
        self._guard(lambda: self._w.add_attachment(name, media_type, data,
                                                   self._attachment_time_ns))


def record_direct(path: str | Path, run: RigRun, *, decode: bool = True,
                  block_s: float = 1.0) -> Path:
    """Write `run` as a rigval recording (blocks of `block_s` rig seconds) into `path`.

    A write error (full disk) stops with the RecordingWriter's one line and leaves the
    file as written, readable up to its last whole chunk."""
    path = Path(path)
    if not path.parent.is_dir():
        raise RigvalError(f"output directory does not exist: {path.parent}")
    frames = run.traffic.frames
    with _FixedTimeWriter(path, run.traffic.start_ns, chunk_s=math.inf) as writer:
        writer.add_session_metadata(session_metadata(run), run.files)
        writer.add_bus(BUS_NAME, dbcs=[(run.dbc_name, run.dbc_text)], config=BUS_CONFIG,
                       decode=decode)
        ts = frames.timestamp_ns
        step = int(block_s * 1e9)
        edges = np.searchsorted(ts, np.arange(int(ts[0]), int(ts[-1]) + step, step))
        edges = np.append(edges, len(frames))
        for lo, hi in zip(edges[:-1], edges[1:], strict=True):
            if hi > lo:
                writer.write_bus_frames(BUS_NAME, frames.take(slice(lo, hi)))
        writer.write_bus_stats(BUS_NAME, {"frames": len(frames),
                                          "error_frames": run.traffic.stats["error_frames"],
                                          "lost_frames": 0})
    return path
