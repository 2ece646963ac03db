"""Decode a rig recording: file -> decoded DataFrames per message, rigval vs asammdf.

rigval: `rigval.analysis.decode.decode_recording` on an MCAP recording (raw blocks read with
`rigval.acquisition.recording_reader.read_blocks`, decoded from their packed payloads; the
`read_raw` + `decode_frames` path is reported beside it). asammdf: `MDF(file).extract_bus_logging` on an MF4
holding the same frames (bus logging, CAN_DataFrame). Both from files written beforehand
(not timed). Goal: >= 5M frames/s end to end and >= 4x asammdf.
"""

import tempfile
import time
from pathlib import Path

import numpy as np

from rigval.acquisition.attachments import _parsed_dbc, read_bus_dbcs
from rigval.acquisition.dbc import load_dbc, rig_dbc_path
from rigval.acquisition.raw_frames import FD_DLC_TO_LEN, FLAG_EXTENDED, FLAG_FD, RawFrames
from rigval.acquisition.recording_reader import read_raw
from rigval.acquisition.recording_writer import write_recording
from rigval.analysis.decode import decode_frames, decode_recording

DURATION_S = 3600.0  # one hour of rig traffic at 430 frames/s: 1.55M frames
GOAL_FRAMES_PER_S = 5e6
GOAL_RATIO = 4.0


def rig_traffic(duration_s: float = DURATION_S, seed: int = 0) -> RawFrames:
    """Every rig.dbc message at its GenMsgCycleTime, random payloads, merged in time order."""
    db = load_dbc(rig_dbc_path())
    rng = np.random.default_rng(seed)
    parts = []
    for msg in db.messages:
        cycle_ms = msg.dbc.attributes["GenMsgCycleTime"].value if msg.dbc else 10
        t = np.arange(0, duration_s, cycle_ms / 1000.0)
        data = rng.integers(0, 256, (t.size, 64), dtype=np.uint8)
        data[:, msg.length :] = 0
        for sig in msg.signals:
            if sig.is_multiplexer:
                data[:, sig.start // 8] = np.arange(t.size) % 2
        flags = (FLAG_EXTENDED if msg.is_extended_frame else 0) | (FLAG_FD if msg.is_fd else 0)
        parts.append((t, msg.frame_id, flags, msg.length, data))
    t = np.concatenate([p[0] for p in parts])
    order = np.argsort(t, kind="stable")
    n = t.size
    length = np.concatenate([np.full(p[0].size, p[3], np.uint8) for p in parts])[order]
    return RawFrames.from_matrix(
        timestamp_ns=(1_700_000_000_000_000_000 + t[order] * 1e9).astype(np.int64),
        arbitration_id=np.concatenate([np.full(p[0].size, p[1], np.uint32) for p in parts])[order],
        flags=np.concatenate([np.full(p[0].size, p[2], np.uint8) for p in parts])[order],
        dlc=np.searchsorted(FD_DLC_TO_LEN, length).astype(np.uint8),
        length=length,
        data=np.concatenate([p[4] for p in parts])[order],
        bus=np.zeros(n, np.uint16),
        bus_names=["can0"],
    )


def write_mf4(path: Path, frames: RawFrames) -> None:
    """The same frames as an ASAM MDF 4 bus-logging file (CAN_DataFrame group)."""
    from asammdf import MDF, Signal
    from asammdf.blocks.v4_blocks import SourceInformation
    from asammdf.blocks.v4_constants import BUS_TYPE_CAN, SOURCE_BUS
    from can.io.mf4 import STD_DTYPE

    rec = np.zeros(len(frames), dtype=STD_DTYPE)
    rec["CAN_DataFrame.BusChannel"] = 1
    rec["CAN_DataFrame.ID"] = frames.arbitration_id
    rec["CAN_DataFrame.IDE"] = (frames.flags & FLAG_EXTENDED) != 0
    rec["CAN_DataFrame.DLC"] = frames.dlc
    rec["CAN_DataFrame.DataLength"] = frames.length
    rec["CAN_DataFrame.DataBytes"][:, : frames.data.shape[1]] = frames.data
    rec["CAN_DataFrame.EDL"] = (frames.flags & FLAG_FD) != 0
    mdf = MDF(version="4.10")
    t = (frames.timestamp_ns - frames.timestamp_ns[0]) / 1e9
    mdf.append(
        Signal(
            name="CAN_DataFrame",
            samples=rec,
            timestamps=t,
            source=SourceInformation(source_type=SOURCE_BUS, bus_type=BUS_TYPE_CAN),
        )
    )
    mdf.save(path, overwrite=True, compression=0)
    mdf.close()


def _best_of(fn, repeats: int) -> float:
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        fn()
        times.append(time.perf_counter() - start)
    return min(times)


def run() -> dict:
    from asammdf import MDF

    frames = rig_traffic()
    n = len(frames)
    dbc_path = rig_dbc_path()
    with tempfile.TemporaryDirectory() as tmp:
        mcap_path = Path(tmp) / "bench.mcap"
        mf4_path = Path(tmp) / "bench.mf4"
        write_recording(
            mcap_path, frames, dbcs={"can0": [("rig.dbc", dbc_path.read_text())]}, decode=False
        )
        write_mf4(mf4_path, frames)

        def rigval_decode():
            _parsed_dbc.cache_clear()  # the DBC parse counts, as it does for asammdf
            return decode_recording(mcap_path)

        def rigval_decode_dbc_cached():
            return decode_recording(mcap_path)

        def via_read_raw():
            db = read_bus_dbcs(mcap_path)["can0"]
            return decode_frames(read_raw(mcap_path), db)

        def decode_only():
            return decode_frames(frames, db_mem)

        def asammdf_decode():
            with MDF(mf4_path) as mdf:
                out = mdf.extract_bus_logging({"CAN": [(str(dbc_path), 0)]})
                out.close()

        db_mem = load_dbc(dbc_path)
        decoded = rigval_decode()
        rigval_s = _best_of(rigval_decode, 3)
        cached_s = _best_of(rigval_decode_dbc_cached, 3)
        decode_s = _best_of(decode_only, 3)
        read_raw_s = _best_of(via_read_raw, 1)
        asammdf_s = _best_of(asammdf_decode, 1)
    fps = n / rigval_s
    ratio = asammdf_s / rigval_s
    return {
        "frames": n,
        "messages_decoded": len(decoded),
        "rigval_end_to_end_s": round(rigval_s, 4),
        "rigval_end_to_end_dbc_cached_s": round(cached_s, 4),
        "rigval_decode_only_s": round(decode_s, 4),
        "rigval_read_raw_then_decode_s": round(read_raw_s, 4),
        "asammdf_extract_bus_logging_s": round(asammdf_s, 3),
        "frames_per_s": round(fps),
        "decode_only_frames_per_s": round(n / decode_s),
        "asammdf_frames_per_s": round(n / asammdf_s),
        "ratio_vs_asammdf": round(ratio, 2),
        "goal": f">= {GOAL_FRAMES_PER_S:.0e} frames/s end to end, >= {GOAL_RATIO}x asammdf",
        "meets_goal": bool(fps >= GOAL_FRAMES_PER_S and ratio >= GOAL_RATIO),
    }
