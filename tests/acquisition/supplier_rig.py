"""A supplier's DBC (own names, units and signs, no CanonicalName attributes), a signal map
for it and a recording of its frames: the fixtures of the signal-map tests."""

from pathlib import Path

import numpy as np

from rigval.acquisition.dbc import load_dbc_text
from rigval.acquisition.raw_frames import RawFrames

SUPPLIER_DBC = """VERSION ""

NS_ :

BS_:

BU_: INV VEH LOGGER

BO_ 256 INV_Mech: 8 INV
 SG_ Trq_Mot : 0|16@1- (0.1,0) [-400|400] "Nm" LOGGER
 SG_ n_Mot : 16|16@1- (0.1,0) [-2000|2000] "rad/s" LOGGER
 SG_ T_Mot : 32|8@1+ (1,-40) [-40|215] "degF" LOGGER

BO_ 257 INV_Elec: 8 INV
 SG_ I_DC : 0|32@1- (1,0) [-800000|800000] "mA" LOGGER
 SG_ U_DC : 32|16@1+ (0.05,0) [0|1000] "V" LOGGER

BO_ 258 VEH_Speed: 8 VEH
 SG_ v_Veh : 0|16@1+ (0.01,0) [0|100] "m/s" LOGGER
"""

# I_DC is + when charging (the supplier's convention): rigval's dc_current_a is + discharging.
SIGNAL_MAP = """[signals]
motor_torque_nm = "INV_Mech.Trq_Mot"
motor_speed_rpm = "INV_Mech.n_Mot"
motor_temp_c = "INV_Mech.T_Mot"
dc_current_a = { signal = "INV_Elec.I_DC", scale = -1 }
dc_voltage_v = "can0/INV_Elec.U_DC"
vehicle_speed_kmh = "VEH_Speed.v_Veh"
"""

EPOCH_NS = 1_767_225_600_000_000_000
N = 200  # 10 s at 20 Hz


def dbc_values() -> dict[str, np.ndarray]:
    """The physical values (in the DBC's units) sent in each frame, on the DBC's grid."""
    k = np.arange(N, dtype=np.float64)
    return {
        "Trq_Mot": np.round(120 * np.sin(k / 15), 1),
        "n_Mot": np.round(k * 4.0, 1),
        "T_Mot": np.round(100 + k / 4),
        "I_DC": np.round(-150_000 * np.sin(k / 20)),
        "U_DC": np.round((380 + np.cos(k / 7)) * 20) / 20,
        "v_Veh": np.round(k * 0.1, 2),
    }


def hand_converted() -> dict[str, np.ndarray]:
    """The canonical signals computed by hand from `dbc_values`."""
    v = dbc_values()
    return {
        "motor_torque_nm": v["Trq_Mot"],
        "motor_speed_rpm": v["n_Mot"] * 60 / (2 * np.pi),
        "motor_temp_c": (v["T_Mot"] - 32) * 5 / 9,
        "dc_current_a": -v["I_DC"] / 1000,
        "dc_voltage_v": v["U_DC"],
        "vehicle_speed_kmh": v["v_Veh"] * 3.6,
    }


def supplier_frames(omit_messages: tuple[str, ...] = ()) -> RawFrames:
    """Every message of the supplier DBC at 20 Hz, encoded by cantools, on bus can0."""
    db = load_dbc_text(SUPPLIER_DBC)
    values = dbc_values()
    rows = []
    for k, msg in enumerate(m for m in db.messages if m.name not in omit_messages):
        data = np.zeros((N, 8), np.uint8)
        for i in range(N):
            data[i] = np.frombuffer(
                msg.encode({s.name: values[s.name][i] for s in msg.signals}), np.uint8)
        ts = EPOCH_NS + np.arange(N, dtype=np.int64) * 50_000_000 + k * 1000
        rows.append((ts, np.full(N, msg.frame_id, np.uint32), data))
    ts = np.concatenate([r[0] for r in rows])
    order = np.argsort(ts, kind="stable")
    n = ts.size
    return RawFrames.from_matrix(ts[order], np.concatenate([r[1] for r in rows])[order],
                     np.zeros(n, np.uint8), np.full(n, 8, np.uint8), np.full(n, 8, np.uint8),
                     np.concatenate([r[2] for r in rows])[order], np.zeros(n, np.uint16),
                     ["can0"])


def sample_times_s() -> np.ndarray:
    """Seconds from the first frame of each INV_Mech frame (message 0 of the DBC)."""
    return np.arange(N) * 0.05


def write_files(tmp_path: Path, signal_map: str = SIGNAL_MAP) -> tuple[Path, Path]:
    """supplier.dbc and signal-map.toml in tmp_path."""
    dbc, smap = tmp_path / "supplier.dbc", tmp_path / "signal-map.toml"
    dbc.write_text(SUPPLIER_DBC, encoding="utf-8")
    smap.write_text(signal_map, encoding="utf-8")
    return dbc, smap
