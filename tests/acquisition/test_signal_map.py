"""Signal maps: parsing errors, unit conversion, resolution against DBCs, attachment at logging."""

import numpy as np
import pytest

from rigval.acquisition.dbc import load_dbc, load_dbc_text, rig_dbc_path
from rigval.acquisition.logger import LoggingSession, SessionOptions
from rigval.acquisition.recording_reader import read_attachments
from rigval.acquisition.rig_profile import BusConfig, load_profile
from rigval.acquisition.signal_map import (
    VIA_ATTRIBUTE,
    VIA_MAP,
    load_signal_map,
    parse_signal_map,
    resolve_signals,
    unit_conversion,
)
from rigval.base.errors import RigvalError
from tests.acquisition.supplier_rig import SIGNAL_MAP, SUPPLIER_DBC


@pytest.mark.parametrize("body, message", [
    ('motor_torq_nm = "INV_Mech.Trq_Mot"',
     "signals.motor_torq_nm: unknown canonical signal (closest: motor_torque_nm"),
    ('time_s = "INV_Mech.Trq_Mot"', "signals.time_s: unknown canonical signal"),
    ('dc_current_a = { signal = "INV_Elec.I_DC", scale = "-1" }',
     "signals.dc_current_a.scale: expected a finite number, got '-1'"),
    ('dc_current_a = { signal = "INV_Elec.I_DC", scale = true }',
     "signals.dc_current_a.scale: expected a finite number, got True"),
    ('dc_current_a = { signal = "INV_Elec.I_DC", scale = 0 }',
     "signals.dc_current_a.scale: must not be 0"),
    ('dc_current_a = { signal = "INV_Elec.I_DC", offset = nan }',
     "signals.dc_current_a.offset: expected a finite number, got nan"),
    ('dc_current_a = { signal = "INV_Elec.I_DC", gain = 2 }',
     "signals.dc_current_a: unknown key 'gain'"),
    ('dc_current_a = { scale = 2 }', "signals.dc_current_a: missing 'signal'"),
    ('dc_current_a = { signal = "INV_Elec.I_DC", unit = 3 }',
     "signals.dc_current_a.unit: expected a unit string, got 3"),
    ('dc_current_a = "I_DC"', "signals.dc_current_a: expected \"Message.Signal\""),
    ('dc_current_a = "a/b/M.S"', "signals.dc_current_a: expected \"Message.Signal\""),
    ('dc_current_a = 7', "signals.dc_current_a: expected \"Message.Signal\""),
    ('dc_current_a = "INV_Elec.I_DC"\ndc_power_kw = "INV_Elec.I_DC"',
     "signals.dc_power_kw: INV_Elec.I_DC is already mapped to dc_current_a"),
])
def test_bad_map_entries_are_one_line_errors_naming_file_and_key(tmp_path, body, message):
    path = tmp_path / "lab-map.toml"
    path.write_text(f"[signals]\n{body}\n", encoding="utf-8")
    with pytest.raises(RigvalError) as info:
        load_signal_map(path)
    text = str(info.value)
    assert text.startswith(f"{path}: ") and message in text and "\n" not in text


@pytest.mark.parametrize("text, message", [
    ("signals = 3\n", "[signals] must be a table"),
    ("[signal]\n", "unknown key 'signal'"),
    ("", "needs a [signals] table"),
    ("[signals\n", "not valid TOML"),
])
def test_bad_map_files_are_one_line_errors(text, message):
    with pytest.raises(RigvalError) as info:
        parse_signal_map(text, "m.toml")
    assert str(info.value).startswith("m.toml: ") and message in str(info.value)


def test_missing_map_file_is_an_error(tmp_path):
    with pytest.raises(RigvalError, match="signal map not found"):
        load_signal_map(tmp_path / "none.toml")
    assert load_signal_map(None) is None


@pytest.mark.parametrize("src, dst, a, b", [
    ("rad/s", "rpm", 30 / np.pi, 0.0),
    ("mA", "A", 1e-3, 0.0),
    ("W", "kW", 1e-3, 0.0),
    ("degF", "degC", 5 / 9, -160 / 9),
    ("K", "degC", 1.0, -273.15),
    ("m/s", "km/h", 3.6, 0.0),
    ("Nm", "N*m", 1.0, 0.0),   # "Nm" is a newton-metre in a DBC, not pint's unit
    ("%", "", 0.01, 0.0),      # an efficiency in percent -> the 0-1 canonical
    ("", "A", 1.0, 0.0),       # no unit: taken as the canonical one
    ("-", "A", 1.0, 0.0),      # unknown to pint: likewise
])
def test_unit_conversions_are_pint_s(src, dst, a, b):
    got = unit_conversion(src, dst)
    assert got == pytest.approx((a, b), abs=1e-12)


def test_incompatible_units_do_not_convert():
    assert unit_conversion("V", "A") is None


def test_resolution_without_a_map_is_the_dbc_attributes():
    db = load_dbc(rig_dbc_path())
    sources = resolve_signals({"can0": db})["can0"]
    src = sources[("MCU_Power", "DcCurrent")]
    assert (src.canonical, src.bus, src.unit, src.scale, src.offset, src.via) == (
        "dc_current_a", "can0", "A", 1.0, 0.0, VIA_ATTRIBUTE)
    values = np.array([1.0, -2.0])
    assert src.apply(values) is values  # no copy for the identity


def test_a_map_wins_over_the_attributes_of_its_canonical_names():
    db = load_dbc(rig_dbc_path())
    smap = parse_signal_map('[signals]\ndc_current_a = { signal = "PSU_Status.SupplyCurrent", '
                            'scale = -1 }\n', "m.toml")
    sources = resolve_signals({"a": db, "b": db}, smap)
    for bus in ("a", "b"):
        assert ("MCU_Power", "DcCurrent") not in sources[bus]  # the attribute lost
        src = sources[bus][("PSU_Status", "SupplyCurrent")]
        assert (src.canonical, src.scale, src.via) == ("dc_current_a", -1.0, VIA_MAP)
    assert sources["a"][("MCU_Power", "DcVoltage")].via == VIA_ATTRIBUTE
    np.testing.assert_array_equal(src.apply(np.array([2.0, -3.0])), [-2.0, 3.0])


def test_profile_signals_table_is_a_map_and_logging_attaches_it(tmp_path):
    profile = tmp_path / "rig.toml"
    profile.write_text(
        f'[[bus]]\nname = "inv"\ninterface = "virtual"\nchannel = "sigmap-test"\n'
        f'dbc = "supplier.dbc"\n\n{SIGNAL_MAP.replace("can0/", "inv/")}', encoding="utf-8")
    (tmp_path / "supplier.dbc").write_text(SUPPLIER_DBC, encoding="utf-8")
    loaded = load_profile(profile)
    assert {e.canonical for e in loaded.signal_map.entries} >= {"dc_current_a", "motor_temp_c"}
    out = tmp_path / "s.mcap"
    session = LoggingSession(loaded.buses, SessionOptions(out=out, duration_s=0.2,
                             signal_map=loaded.signal_map, recording_process=False),
                             status=False)
    session.run()
    attached = read_attachments(out)["signal-map.toml"].decode()
    assert set(parse_signal_map(attached, "x").entries) == set(loaded.signal_map.entries)


def test_logging_refuses_a_map_the_dbcs_lack_before_opening_a_file(tmp_path):
    (tmp_path / "supplier.dbc").write_text(SUPPLIER_DBC, encoding="utf-8")
    bus = BusConfig(name="inv", interface="virtual", channel="sigmap-bad",
                    dbc=[tmp_path / "supplier.dbc"])
    smap = parse_signal_map('[signals]\nsoc_pct = "BMS.Soc"\n', "m.toml")
    with pytest.raises(RigvalError, match="m.toml: signals.soc_pct: no message 'BMS'"):
        LoggingSession([bus], SessionOptions(out=tmp_path / "s.mcap", signal_map=smap),
                       status=False)
    assert not (tmp_path / "s.mcap").exists()


def test_live_view_logs_mapped_signals_converted(tmp_path):
    from rigval.acquisition.live_view import RerunLiveSink
    from tests.acquisition.supplier_rig import hand_converted, supplier_frames

    db = load_dbc_text(SUPPLIER_DBC)
    smap = parse_signal_map(SIGNAL_MAP, "m.toml")
    sent = []
    sink = RerunLiveSink(db, rrd_path=tmp_path / "l.rrd", signal_map=smap, flush_period_s=0.0,
                         max_rate_hz=1000.0)
    sink._send = lambda entity, t, y: sent.append((entity, y))
    sink.push(supplier_frames())
    sink.close()
    got = np.concatenate([y for e, y in sent if e == "live/dc_current_a"])
    np.testing.assert_allclose(got, hand_converted()["dc_current_a"], atol=1e-12)
    assert not sink.errors
