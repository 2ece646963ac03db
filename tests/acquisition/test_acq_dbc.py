"""rig.dbc: what it must contain, its canonical mapping, and one-line errors for bad DBCs."""

import pytest

from rigval.acquisition.dbc import (
    canonical_names,
    load_dbc,
    load_dbc_text,
    load_dbc_texts,
    rig_dbc_path,
)
from rigval.base.errors import RigvalError
from rigval.base.signals import BY_NAME

REQUIRED_CANONICAL = {
    "motor_speed_rpm", "motor_torque_nm", "dc_voltage_v", "dc_current_a", "motor_temp_c",
    "inverter_temp_c", "gear", "target_gear", "shift_in_progress", "clutch1_state",
    "clutch2_state", "accel_pedal_pct", "brake_pedal_pct", "target_speed_kmh", "soc_pct",
    "halfshaft_torque_nm", "output_shaft_speed_rpm", "supply_voltage_v", "supply_current_a",
}


@pytest.fixture(scope="module")
def db():
    return load_dbc(rig_dbc_path())


def test_canonical_names_cover_the_rig_and_exist_in_the_vocabulary(db):
    names = canonical_names(db)
    assert set(names.values()) >= REQUIRED_CANONICAL
    assert set(names.values()) <= set(BY_NAME)
    assert len(set(names.values())) == len(names)  # one DBC signal per canonical name
    assert names[("MCU_Power", "DcCurrent")] == "dc_current_a"


def test_dbc_has_the_frame_kinds_decoders_must_handle(db):
    msgs = db.messages
    assert any(s.byte_order == "big_endian" for m in msgs for s in m.signals)
    assert any(m.is_multiplexed() for m in msgs)
    assert any(m.is_extended_frame and m.frame_id > 0x7FF for m in msgs)
    assert any(m.is_fd and m.length == 64 for m in msgs)
    assert any(s.is_signed for m in msgs for s in m.signals)
    assert any(s.offset != 0 for m in msgs for s in m.signals)
    assert {m.cycle_time for m in msgs} == {10, 20, 100}
    tcu = db.get_message_by_name("TCU_Status")
    assert tcu.get_signal_by_name("Clutch1State").choices[2] == "Closed"


def test_units_match_the_canonical_units(db):
    unit_map = {"N*m": "Nm", "degC": "degC", "%": "%", "km/h": "km/h", "rpm": "rpm", "V": "V",
                "A": "A", "kW": "kW", "km": "km", "": ""}
    for (msg, sig), canon in canonical_names(db).items():
        dbc_unit = db.get_message_by_name(msg).get_signal_by_name(sig).unit or ""
        assert dbc_unit == unit_map[BY_NAME[canon].unit], (msg, sig)


def test_dc_current_is_big_endian_signed_and_round_trips(db):
    m = db.get_message_by_name("MCU_Power")
    data = m.encode({"DcVoltage": 380.0, "DcCurrent": -12.5, "DcPower": -4.75,
                     "MCU_PowerCounter": 3})
    assert data[0:2] == (7600).to_bytes(2, "big")  # 380 V / 0.05 V
    assert m.decode(data)["DcCurrent"] == pytest.approx(-12.5)


def test_missing_dbc_is_one_line():
    with pytest.raises(RigvalError, match="DBC file not found") as info:
        load_dbc("/no/such/file.dbc")
    assert "\n" not in str(info.value)


@pytest.mark.parametrize("text", [
    'VERSION ""\nBO_ 1 X: 8 A\n SG_ S : 0|8@1+ (1,0) [0|1] "" B\n SG_ T 0|8@1+\n',
    'BO_ 1 X: 8 A\n SG_ S : 0|80@1+ (1,0) [0|1] "" B\n',
    "not a dbc at all\n",
    'VERSION ""\n\n',
])
def test_bad_dbc_text_is_one_line(text):
    with pytest.raises(RigvalError, match="bad.dbc: invalid DBC") as info:
        load_dbc_text(text, "bad.dbc")
    assert "\n" not in str(info.value)


DEGREE_DBC = ('VERSION ""\nBU_: A\nBO_ 1 X: 8 A\n SG_ T : 0|8@1+ (1,-40) [0|0] "\u00b0C" A\n')
OVERLAP_DBC = ('VERSION ""\nBU_: A\nBO_ 2 Y: 8 A\n SG_ P : 0|8@1+ (1,0) [0|0] "" A\n'
               ' SG_ Q : 4|8@1+ (1,0) [0|0] "" A\n')


@pytest.mark.parametrize("encoding", ["utf-8", "cp1252"])
def test_dbc_file_reads_as_utf8_else_cp1252(tmp_path, encoding):
    path = tmp_path / "t.dbc"
    path.write_bytes(DEGREE_DBC.encode(encoding))
    assert load_dbc(path).get_message_by_name("X").get_signal_by_name("T").unit == "\u00b0C"


def test_several_dbcs_merge_and_a_bad_one_is_named_in_one_line():
    db = load_dbc_texts([("x.dbc", DEGREE_DBC), ("y.dbc", OVERLAP_DBC.replace("4|8", "8|8"))])
    assert [m.name for m in db.messages] == ["X", "Y"]
    with pytest.raises(RigvalError, match="y.dbc: invalid DBC") as info:
        load_dbc_texts([("x.dbc", DEGREE_DBC), ("y.dbc", OVERLAP_DBC)])
    assert "\n" not in str(info.value)


@pytest.mark.parametrize("signal", ["-65|8@1+", "-1|8@0+", "0|65@1+"])
def test_lenient_dbc_still_refuses_a_signal_no_frame_holds(signal):
    text = f'BO_ 1 X: 64 A\n SG_ S : {signal} (1,0) [0|0] "" A\n'
    with pytest.raises(RigvalError, match="x.dbc: invalid DBC: signal S of X .* fits no frame"):
        load_dbc_text(text, "x.dbc", strict=False)


def test_strict_by_default_and_can_be_relaxed():
    with pytest.raises(RigvalError, match="o.dbc: invalid DBC"):
        load_dbc_text(OVERLAP_DBC, "o.dbc")
    db = load_dbc(OVERLAP_DBC, strict=False)
    assert [s.name for s in db.get_message_by_name("Y").signals] == ["P", "Q"]
