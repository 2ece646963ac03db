"""Build a rig recording from a simulator frame: rig.dbc messages encoded by cantools,
optionally delayed, clock-stretched or with signals left out (test fixture helper)."""

from pathlib import Path

import numpy as np
import pandas as pd

from rigval.acquisition.dbc import load_dbc, rig_dbc_path
from rigval.acquisition.raw_frames import FLAG_EXTENDED, FLAG_FD, RawFrames
from rigval.acquisition.recording_writer import write_recording

EPOCH_NS = 1_760_000_000_000_000_000
# message -> {DBC signal: canonical column} (what the rig sends)
LAYOUT = {
    "MCU_Status": {"MotorSpeed": "motor_speed_rpm", "MotorTorque": "motor_torque_nm"},
    "MCU_Power": {
        "DcVoltage": "dc_voltage_v",
        "DcCurrent": "dc_current_a",
        "DcPower": "dc_power_kw",
    },
    "TCU_Status": {"Gear": "gear"},
    "VCU_Driver": {
        "AccelPedal": "accel_pedal_pct",
        "BrakePedal": "brake_pedal_pct",
        "TargetSpeed": "target_speed_kmh",
        "VehicleSpeed": "vehicle_speed_kmh",
    },
}


def _clip(msg, name, values):
    sig = msg.get_signal_by_name(name)
    return np.clip(values, sig.minimum if sig.minimum is not None else -1e12, sig.maximum or 1e12)


def build_frames(
    frame: pd.DataFrame,
    *,
    delay_s: float = 0.0,
    drift_ppm: float = 0.0,
    every: int = 2,
    omit: tuple[str, ...] = (),
) -> RawFrames:
    """RawFrames of the rig messages for every `every`-th row of a simulator frame; the rig
    clock reads t * (1 + drift) + delay for simulator time t."""
    db = load_dbc(rig_dbc_path())
    rows = frame.iloc[::every].reset_index(drop=True)
    t_ns = EPOCH_NS + np.round((rows["time_s"] * (1 + drift_ppm * 1e-6) + delay_s) * 1e9)
    parts = []
    for k, (message, layout) in enumerate(LAYOUT.items()):
        msg = db.get_message_by_name(message)
        cols = {
            s: _clip(msg, s, rows[c].to_numpy(float)) for s, c in layout.items() if c not in omit
        }
        if not cols:
            continue
        full = {s.name: 0 for s in msg.signals} | {}
        data = np.zeros((len(rows), 8), np.uint8)
        for i in range(len(rows)):
            values = full | {s: float(v[i]) for s, v in cols.items()}
            data[i] = np.frombuffer(msg.encode(values, strict=False), np.uint8)
        parts.append((t_ns + k * 1000, msg, data))
    if "soc_pct" not in omit:
        msg = db.get_message_by_name("VCU_Energy")
        data = np.zeros((len(rows), 8), np.uint8)
        soc = _clip(msg, "Soc", rows["soc_pct"].to_numpy(float))
        for i in range(len(rows)):
            values = {"EnergyMux": 0, "Soc": soc[i], "BatteryTemp": 25, "RangeEstimate": 0}
            data[i] = np.frombuffer(msg.encode(values, strict=False), np.uint8)
        parts.append((t_ns + 9000, msg, data))
    ts = np.concatenate([p[0] for p in parts]).astype(np.int64)
    order = np.argsort(ts, kind="stable")
    ids = np.concatenate([np.full(p[2].shape[0], p[1].frame_id, np.uint32) for p in parts])
    flags = np.concatenate(
        [
            np.full(
                p[2].shape[0],
                (FLAG_EXTENDED if p[1].is_extended_frame else 0) | (FLAG_FD if p[1].is_fd else 0),
                np.uint8,
            )
            for p in parts
        ]
    )
    data = np.concatenate([p[2] for p in parts])
    n = ts.size
    return RawFrames.from_matrix(
        timestamp_ns=ts[order],
        arbitration_id=ids[order],
        flags=flags[order],
        dlc=np.full(n, 8, np.uint8),
        length=np.full(n, 8, np.uint8),
        data=data[order],
        bus=np.zeros(n, np.uint16),
        bus_names=["can0"],
    )


def write_synthetic_recording(
    path: Path, frame: pd.DataFrame, *, metadata: dict | None = None, **kwargs
) -> Path:
    frames = build_frames(frame, **kwargs)
    write_recording(
        path,
        frames,
        dbcs={"can0": [("rig.dbc", rig_dbc_path().read_text())]},
        metadata=metadata,
        decode=False,
    )
    return path
