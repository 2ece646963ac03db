"""The virtual rig: encoding equal to cantools, the rig's physics against hand
calculations, traffic timing/faults, determinism, the direct recording and bad input."""

import subprocess
import sys
from dataclasses import replace

import numpy as np
import pandas as pd
import pytest

from rigval.acquisition.dbc import load_dbc, rig_dbc_path
from rigval.acquisition.raw_frames import FLAG_ERROR, RawFrames
from rigval.acquisition.recording_reader import read_metadata, read_raw
from rigval.acquisition.virtual_rig import TWO_BUSES, RigConfig, build_run, record_direct
from rigval.acquisition.virtual_rig.encode import encode_columns
from rigval.acquisition.virtual_rig.plant import rig_schedule, run_plant
from rigval.analysis.decode import decode_frames
from rigval.analysis.shift_events import detect_shifts
from rigval.base.errors import RigvalError
from rigval.cli.main import main
from rigval.sims.cycles import Cycle
from rigval.sims.shift_schedule import resolve_schedule, speed_only_schedule
from rigval.sims.simulate import simulate
from rigval.sims.vehicle import load_vehicle

START_NS = 1_767_261_600_000_000_000


@pytest.fixture(scope="module")
def db():
    return load_dbc(rig_dbc_path())


@pytest.fixture(scope="module")
def nedc_plant():
    return run_plant("nedc", "general")


@pytest.fixture(scope="module")
def short_run():
    return build_run("nedc", "general", None, RigConfig(seed=7), START_NS, duration_s=120.0)


def test_encoding_equals_cantools_for_every_message(db):
    rng = np.random.default_rng(1)
    n = 300
    for message in db.messages:
        physical = {}
        for sig in message.signals:
            lo, hi = sig.minimum, sig.maximum
            physical[sig.name] = (rng.integers(0, 2, n) if sig.is_multiplexer
                                  else rng.uniform(lo, hi, n))
        payload = encode_columns(message, physical, n)
        for i in range(n):
            values = {s.name: physical[s.name][i].item() for s in message.signals
                      if not s.multiplexer_ids
                      or physical[s.multiplexer_signal][i] in s.multiplexer_ids}
            want = message.encode(values, scaling=True, strict=False)
            assert bytes(payload[i]) == want, (message.name, i)


def test_supply_droop_and_power_balance(nedc_plant):
    """V_link = 380 - (R_droop + R_cable) I and V_link I = the sim's DC power (no 12 V)."""
    c = RigConfig()
    f = nedc_plant.frame
    r = c.supply_droop_ohm + c.cable_resistance_ohm
    np.testing.assert_allclose(f.dc_voltage_v, 380.0 - r * f.dc_current_a, atol=1e-9)
    sim = simulate(nedc_plant.rig_vehicle, nedc_plant.cycle, nedc_plant.rig_schedule, dt_s=0.01)
    p_sim_kw = sim.frame.dc_voltage_v * sim.frame.dc_current_a / 1e3
    np.testing.assert_allclose(f.dc_power_kw, p_sim_kw, atol=1e-6)
    assert f.dc_voltage_v.min() > 370.0  # droop at the highest current


def test_soc_counts_dc_current_from_95_percent(nedc_plant):
    """Paper sec 6: SOC = SOC_0 - int I dt / (3600 Q), SOC_0 = 95 %, Q = 66 Ah."""
    f = nedc_plant.frame
    assert f.soc_pct.iloc[0] == 95.0
    i = np.where(f.dc_current_a > 0, f.dc_current_a, 0.99 * f.dc_current_a)
    ah = np.trapezoid(i, f.time_s) / 3600.0
    assert f.soc_pct.iloc[-1] == pytest.approx(95.0 - 100.0 * ah / 66.0, abs=1e-9)
    assert 85.0 < f.soc_pct.iloc[-1] < 89.0  # paper Table 3: 93.7 -> 86.2 over one NEDC


def test_rig_controller_has_higher_torque_peaks_at_low_speed(nedc_plant):
    sim = simulate(load_vehicle(), "nedc", "general", dt_s=0.01).frame
    rig = nedc_plant.frame

    def peak(f):
        low = (f.motor_speed_rpm < 1500) & (f.motor_torque_nm > 0)
        return f.motor_torque_nm[low].max()

    assert peak(rig) > 1.05 * peak(sim)


def test_target_gear_leads_the_engaged_gear_by_the_shift_time(nedc_plant):
    f = nedc_plant.frame
    gear, target = f.gear.to_numpy(), f.target_gear.to_numpy()
    changes = np.flatnonzero(np.diff(gear) != 0) + 1
    assert changes.size > 0
    steps = round(RigConfig().shift_duration_s / 0.01)
    for k in changes:
        assert target[k - steps] == gear[k] != gear[k - 1]
        assert f.shift_in_progress.iloc[k - steps:k].all()
        assert target[k - steps - 1] == gear[k - 1]


def _shifts_with_speed(frame):
    shifts = detect_shifts(frame.time_s.to_numpy(), frame.gear.to_numpy())
    shifts["speed_kmh"] = np.interp(shifts.time_s, frame.time_s, frame.vehicle_speed_kmh)
    return shifts


def test_rig_shifts_like_the_papers_rig_on_nedc_economic():
    """Paper's rig: 9 up-, 9 down-shifts, the first up-shift at ~30 km/h. Without the TCU's
    hysteresis the PI driver's overshoot of the 15 km/h cruises crosses the up-shift line
    (15.4 km/h at low pedal) and the car hunts."""
    shifts = _shifts_with_speed(run_plant("nedc", "economic").frame)
    up, down = shifts[shifts.kind == "up"], shifts[shifts.kind == "down"]
    assert 8 <= len(up) <= 10 and 8 <= len(down) <= 10
    assert 25.0 <= up.speed_kmh.iloc[0] <= 35.0
    hunting = _shifts_with_speed(
        run_plant("nedc", "economic", config=RigConfig(shift_hysteresis_kmh=0.0)).frame)
    assert (hunting.kind == "up").sum() > 15
    assert hunting[hunting.kind == "up"].speed_kmh.iloc[0] < 17.0


def test_rig_schedule_moves_the_lines_apart_by_the_hysteresis():
    schedule = resolve_schedule("economic", load_vehicle())
    tcu = rig_schedule(schedule, RigConfig(shift_hysteresis_kmh=1.5))
    assert tcu.name == schedule.name
    for got, want in zip(tcu.upshift, schedule.upshift, strict=True):
        np.testing.assert_allclose(got.speed_kmh, np.add(want.speed_kmh, 1.5), rtol=0, atol=1e-12)
        assert got.throttle == want.throttle
    for got, want in zip(tcu.downshift, schedule.downshift, strict=True):
        np.testing.assert_allclose(got.speed_kmh, np.maximum(np.subtract(want.speed_kmh, 1.5), 0),
                                   rtol=0, atol=1e-12)
        assert got.throttle == want.throttle
    assert rig_schedule(schedule, RigConfig(shift_hysteresis_kmh=0.0)) is schedule
    slow = rig_schedule(speed_only_schedule([10.0], [0.5], "slow"), RigConfig())
    assert slow.upshift[0].speed_kmh == (11.0, 11.0)
    assert slow.downshift[0].speed_kmh == (0.0, 0.0)  # clipped at standstill
    with pytest.raises(RigvalError, match="shift_hysteresis_kmh"):
        run_plant("nedc", "economic", config=RigConfig(shift_hysteresis_kmh=-1.0))


def test_traffic_rates_counters_and_faults(short_run, db):
    frames, stats = short_run.traffic.frames, short_run.traffic.stats
    assert stats["frames"] == len(frames)
    errors = (frames.flags & FLAG_ERROR) != 0
    assert int(errors.sum()) == stats["error_frames"]
    decoded = decode_frames(frames, db)
    total_s = short_run.traffic.duration_s
    lost_by_counter = 0
    for message in db.messages:
        df = decoded[message.name]
        expected = total_s / (message.cycle_time / 1000.0)
        assert abs(len(df) - expected) <= 2 + stats["lost_frames"], message.name
        counter = next((s for s in message.signals if s.name.endswith("Counter")), None)
        if counter is not None:
            step = np.diff(df[counter.name].to_numpy()) % (1 << counter.length)
            assert set(np.unique(step)) <= {1, 2, 3}
            lost_by_counter += int((step - 1).sum())
    # every lost frame of a message with a counter shows as a counter gap
    assert lost_by_counter <= stats["lost_frames"]


def test_lost_and_error_rates_are_configurable():
    config = RigConfig(seed=3, error_frames_per_s=20.0, lost_frame_probability=0.01)
    run = build_run("nedc", "general", None, config, START_NS, duration_s=30.0)
    s = run.traffic.stats
    sent = s["frames"] - s["error_frames"] + s["lost_frames"]
    assert 400 < s["error_frames"] < 800  # Poisson, mean 600
    assert 0.007 * sent < s["lost_frames"] < 0.013 * sent
    quiet = build_run("nedc", "general", None, replace(config, error_frames_per_s=0.0,
                                                        lost_frame_probability=0.0),
                      START_NS, duration_s=30.0)
    assert quiet.traffic.stats["error_frames"] == quiet.traffic.stats["lost_frames"] == 0


def test_clock_offset_and_drift_place_the_cycle_on_rig_time(db):
    config = RigConfig(seed=1, clock_offset_s=2.5, clock_drift_ppm=500.0)
    run = build_run("nedc", "general", None, config, START_NS, duration_s=60.0)
    df = decode_frames(run.traffic.frames, db, t0_ns=START_NS)["VCU_Driver"]
    # NEDC: the first acceleration starts at 11 s of the cycle
    first = df.time_s[df.TargetSpeed > 0].iloc[0]
    assert first == pytest.approx((11.0 + 2.5) * (1 + 500e-6), abs=0.03)
    assert run.traffic.frames.timestamp_ns[0] >= START_NS


def test_decoded_signals_match_the_plant_within_noise(short_run, db):
    frames, plant, config = short_run.traffic.frames, short_run.plant, short_run.config
    df = decode_frames(frames, db, t0_ns=START_NS)["MCU_Power"]
    t_true = df.time_s / (1 + config.clock_drift_ppm * 1e-6) - config.clock_offset_s
    want = np.interp(t_true, plant.frame.time_s, plant.frame.dc_current_a)
    err = df.DcCurrent - want
    assert abs(err.mean()) < 0.05
    assert err.std() == pytest.approx(np.hypot(config.noise["dc_current_a"], 0.05 / 12**0.5),
                                      rel=0.2)


def test_same_seed_same_traffic_other_seed_differs():
    a = build_run("udds", "general", None, RigConfig(seed=5), START_NS, duration_s=20.0)
    b = build_run("udds", "general", None, RigConfig(seed=5), START_NS, duration_s=20.0)
    c = build_run("udds", "general", None, RigConfig(seed=6), START_NS, duration_s=20.0)
    np.testing.assert_array_equal(a.traffic.frames.timestamp_ns, b.traffic.frames.timestamp_ns)
    np.testing.assert_array_equal(a.traffic.frames.data, b.traffic.frames.data)
    assert not np.array_equal(a.traffic.frames.timestamp_ns[:100],
                              c.traffic.frames.timestamp_ns[:100])


def test_direct_recording_is_byte_identical_and_complete(tmp_path, short_run):
    p1 = record_direct(tmp_path / "a.mcap", short_run)
    p2 = record_direct(tmp_path / "b.mcap", short_run)
    assert p1.read_bytes() == p2.read_bytes()
    frames = read_raw(p1)
    np.testing.assert_array_equal(frames.timestamp_ns, short_run.traffic.frames.timestamp_ns)
    np.testing.assert_array_equal(frames.data, short_run.traffic.frames.data)
    session = read_metadata(p1)["session"]
    assert (session["cycle"], session["schedule"], session["vehicle"], session["rig"],
            session["seed"]) == ("nedc", "general", "c70gb", "virtual", "7")
    assert "host" not in session
    assert not list(tmp_path.glob("*.part"))


def test_bad_output_directory_writes_nothing(tmp_path, short_run):
    with pytest.raises(RigvalError, match="does not exist"):
        record_direct(tmp_path / "missing" / "x.mcap", short_run)


@pytest.mark.parametrize("argv, message", [
    (["--cycle", "nocycle"], "unknown cycle"),
    (["--schedule", "noschedule"], "unknown schedule"),
    (["--duration", "-3"], "duration"),
    (["--loss-rate", "2"], "lost_frame_probability"),
])
def test_rig_cli_bad_input_is_one_line_exit_2(tmp_path, capsys, argv, message):
    out = tmp_path / "x.mcap"
    assert main(["rig", *argv, "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip()
    assert message in err and "\n" not in err and err.startswith("rigval rig: error:")
    assert not list(tmp_path.iterdir())


def test_rig_cli_live_on_virtual_bus_keeps_rig_time(capsys):
    """`rigval rig --interface virtual --speed 20`: every frame arrives, stamped with rig
    time (epoch, now) and spaced as the rig's own traffic, however fast it was sent."""
    import time

    import can

    rx = can.Bus(interface="virtual", channel="test-rig-live")
    before_ns = time.time_ns()
    try:
        assert main(["rig", "--interface", "virtual", "--channel", "test-rig-live",
                     "--schedule", "general", "--duration", "3", "--speed", "20",
                     "--seed", "4", "--quiet"]) == 0
        after_ns = time.time_ns()
        got = []
        while (msg := rx.recv(0)) is not None:
            got.append(msg.timestamp)
    finally:
        rx.shutdown()
    want = build_run("nedc", "general", None, RigConfig(seed=4), START_NS, duration_s=3.0)
    ts = want.traffic.frames.timestamp_ns
    assert len(got) == len(ts)
    got_ns = np.array(got) * 1e9
    # epoch-based rig time that starts during the command (1 us: python-can's float seconds)
    assert before_ns - 1e3 <= got_ns[0] - (ts[0] - START_NS) <= after_ns
    np.testing.assert_allclose(np.diff(got_ns), np.diff(ts), atol=1e3)
    assert "frames sent on virtual" in capsys.readouterr().err


@pytest.mark.slow
def test_rig_out_on_a_full_disk_keeps_what_it_wrote(tmp_path):
    """`rigval rig --out` onto a 2 MiB tmpfs (room for one of its ~1.4 MB chunks): one line
    naming the file, exit 2, and the file stays, holding the traffic's first frames exactly
    (the default run is the nedc-economic fixture's)."""
    import sys
    from pathlib import Path

    from tests.namespaces import run_on_small_disk

    disk, kept = tmp_path / "disk", tmp_path / "kept"
    rigval = Path(sys.executable).with_name("rigval")
    result = run_on_small_disk(f"{rigval} rig --out {disk / 'nedc.mcap'}", disk, "2m", kept)
    assert result.returncode == 2, result.stderr
    assert result.stderr.strip().splitlines() == [
        f"rigval rig: error: write to {disk / 'nedc.mcap'} failed: No space left on device"]
    frames = read_raw(kept / "nedc.mcap")
    fixture = read_raw(Path(__file__).resolve().parents[2] / "recordings" / "nedc-economic.mcap")
    n = len(frames)
    assert 100_000 < n < len(fixture)
    for column in ("timestamp_ns", "arbitration_id", "flags", "length", "data"):
        np.testing.assert_array_equal(getattr(frames, column),
                                      getattr(fixture, column)[:n], err_msg=column)


def test_a_range_test_drives_the_cycle_again_and_says_so():
    """`rigval rig --repeat N`: the plant drives N cycles, the metadata names the cycle once
    and the repeats, so the analysis simulates the same and splits by repetition."""
    from rigval.acquisition.virtual_rig.session import session_metadata
    from rigval.analysis.pipeline import cycle_repeats
    from rigval.sims.cycles import load_cycle

    run = build_run("nedc", "economic", None, RigConfig(seed=1), START_NS, duration_s=5.0,
                    repeats=3)
    nedc = load_cycle("nedc")
    assert run.plant.cycle.duration_s == pytest.approx(3 * nedc.duration_s)
    meta = session_metadata(run)
    assert meta["cycle"] == "nedc" and meta["cycle_repeats"] == "3"
    assert cycle_repeats(meta) == 3
    assert "cycle_repeats" not in session_metadata(build_run("nedc", "economic", None,
                                                             RigConfig(seed=1), START_NS,
                                                             duration_s=5.0))
    for bad in ("0", "x", "-2"):
        with pytest.raises(RigvalError, match="cycle_repeats"):
            cycle_repeats({"cycle_repeats": bad})


@pytest.mark.parametrize("repeats", ["0", "-1"])
def test_rig_repeat_below_one_is_one_line_exit_2(repeats, tmp_path):
    out = tmp_path / "x.mcap"
    proc = subprocess.run([sys.executable, "-m", "rigval.cli.main", "rig", "--repeat", repeats,
                           "--out", str(out)], capture_output=True, text=True)
    assert proc.returncode == 2 and "Traceback" not in proc.stderr
    assert proc.stderr.strip().splitlines() == [
        f"rigval rig: error: cycle repeats must be a whole number >= 1, got {int(repeats)}"]
    assert not out.exists()


FAULTY = RigConfig(seed=11, error_frames_per_s=15.0, lost_frame_probability=0.01,
                   send_jitter_s=0.003, message_buses=dict(TWO_BUSES))
COLUMNS = ("timestamp_ns", "arbitration_id", "flags", "dlc", "length", "data", "bus")


@pytest.fixture(scope="module")
def faulty_run():
    """20 s on two buses with many error and lost frames and a 3 ms jitter (frames cross
    window edges; jitter > half the 10 ms cycle reorders a message's own frames)."""
    return build_run("nedc", "general", None, FAULTY, START_NS, duration_s=20.0)


@pytest.mark.parametrize("window_s", [0.001, 0.0037, 0.01, 0.015, 0.25, 1.0, 7.3, 19.99, 60.0])
def test_windows_of_any_size_give_the_whole_sessions_frames(faulty_run, window_s):
    traffic = faulty_run.traffic
    whole = list(traffic.windows(1000.0))
    assert len(whole) == 1
    whole = whole[0]
    stats = traffic.stats
    assert stats["frames"] == len(whole) and stats["lost_frames"] > 10
    assert stats["error_frames"] == int(np.count_nonzero(whole.flags & FLAG_ERROR)) > 100
    assert set(np.unique(whole.bus)) == {0, 1} and whole.bus_names == ["pt", "dyno"]
    assert np.all(np.diff(whole.timestamp_ns) >= 0)
    parts = list(traffic.windows(window_s))
    assert all(len(p) for p in parts)
    for p, q in zip(parts[:-1], parts[1:], strict=True):  # disjoint windows, in order
        assert p.timestamp_ns[-1] <= q.timestamp_ns[0]
    got = RawFrames.concat(parts)
    for column in COLUMNS:
        np.testing.assert_array_equal(getattr(got, column), getattr(whole, column),
                                      err_msg=column)
    assert got.bus_names == whole.bus_names


def test_the_recording_is_the_same_whatever_the_window(tmp_path, faulty_run, monkeypatch):
    """Byte for byte: the file written from 0.37 s windows is the one from the default
    windows (the 1 s write blocks are cut from the session start, not from the windows)."""
    from rigval.acquisition.virtual_rig.traffic import Traffic

    a = record_direct(tmp_path / "a.mcap", faulty_run)
    traffic = faulty_run.traffic
    monkeypatch.setattr(traffic, "windows", lambda: Traffic.windows(traffic, 0.37))
    b = record_direct(tmp_path / "b.mcap", faulty_run)
    assert a.read_bytes() == b.read_bytes()
    frames = read_raw(a)
    for column in ("timestamp_ns", "arbitration_id", "flags", "length", "data"):
        np.testing.assert_array_equal(getattr(frames, column),
                                      getattr(traffic.frames, column), err_msg=column)


def test_two_builds_of_a_run_record_the_same_bytes(tmp_path):
    paths = [record_direct(tmp_path / f"{i}.mcap",
                           build_run("udds", "economic", None, FAULTY, START_NS, duration_s=15.0))
             for i in range(2)]
    assert paths[0].read_bytes() == paths[1].read_bytes()
    other = build_run("udds", "economic", None, replace(FAULTY, seed=12), START_NS,
                      duration_s=15.0)
    assert record_direct(tmp_path / "o.mcap", other).read_bytes() != paths[0].read_bytes()


def test_windows_are_generated_lazily_one_at_a_time(monkeypatch):
    """The generator encodes only what the next window needs: after the first of 2 s, no
    more frames than 2 s of traffic plus one look-ahead frame per message; no window holds
    more than window_s times the frame rate (plus the frames held back at its edges)."""
    from rigval.acquisition.virtual_rig import traffic as traffic_module

    run = build_run("nedc", "general", None, FAULTY, START_NS, duration_s=120.0)
    traffic = run.traffic
    rate_per_s = sum(1000.0 / m.cycle_time for m in traffic.messages) + 15.0
    encoded = []
    real_encode = traffic_module.encode_columns
    monkeypatch.setattr(traffic_module, "encode_columns",
                        lambda m, physical, n: encoded.append(n) or real_encode(m, physical, n))
    windows = traffic.windows(2.0)
    assert encoded == []  # nothing before the first window is asked for
    first = next(windows)
    per_window = 2.0 * rate_per_s
    assert sum(encoded) <= per_window + len(traffic.messages)
    assert len(first) <= per_window + len(traffic.messages)
    sizes = [len(first), *(len(w) for w in windows)]
    assert len(sizes) == 60
    assert max(sizes) <= 1.2 * per_window  # Poisson error counts vary around 15/s
    assert sum(sizes) == traffic.stats["frames"]


def test_live_traffic_streams_window_by_window_on_two_buses():
    """send_traffic on two virtual channels, 0.5 s windows: each bus receives its frames of
    the whole session, in order, with their rig-time stamps."""
    import can

    from rigval.acquisition.virtual_rig.live import send_traffic

    run = build_run("nedc", "general", None, replace(FAULTY, error_frames_per_s=2.0),
                    START_NS, duration_s=3.0)
    traffic = run.traffic
    names = traffic.bus_names
    rx = [can.Bus(interface="virtual", channel=f"test-stream-{n}") for n in names]
    tx = [can.Bus(interface="virtual", channel=f"test-stream-{n}", preserve_timestamps=True)
          for n in names]
    try:
        stats = send_traffic(tx, traffic, speed=50.0, window_s=0.5)
        got = [[], []]
        for i, bus in enumerate(rx):
            while (msg := bus.recv(0)) is not None:
                got[i].append(round(msg.timestamp * 1e9))
    finally:
        for bus in rx + tx:
            bus.shutdown()
    whole = traffic.frames
    assert stats.sent == len(whole) and stats.skipped == 0
    for i in range(len(names)):
        want = whole.timestamp_ns[whole.bus == i]
        assert len(got[i]) == len(want)
        np.testing.assert_allclose(got[i], want, atol=1e3, rtol=0)  # float seconds


@pytest.fixture(scope="module")
def close_shifts_plant():
    """A three-gear car on a speed-only schedule with its lines 1 km/h apart and no
    inhibit time: every ramp shifts 1-2-3 and back, the next shift engaging 60 rows (one
    shift time) after the last, so its marks overwrite the last one's "complete" rows;
    regen on every stop."""
    veh = load_vehicle()
    car = replace(veh, transmission=replace(veh.transmission, ratios=(12.0, 8.45, 5.36),
                                            rotating_mass_factors=(1.10, 1.08, 1.05)))
    t = np.concatenate([np.array([0.0, 6.0, 8.0, 12.0]) + 14.0 * i for i in range(3)] + [[42.0]])
    v = np.concatenate([[0.0, 40.0, 40.0, 0.0]] * 3 + [[0.0]])
    schedule = speed_only_schedule([18.0, 19.0], [9.0, 10.0], "close")
    return run_plant(Cycle("ramps", t, v), schedule, car,
                     RigConfig(min_time_between_shifts_s=0.0))


@pytest.mark.parametrize("chunk_steps", [2, 7, 59, 60, 61, 997])
def test_streamed_plant_rows_are_the_whole_trace_plant(close_shifts_plant, chunk_steps):
    """Every column bit for bit, whatever the chunk: the integrals (SOC, energies,
    distance) and thermal filters carried across chunks, the shift marks held back until
    the rows after them are known, overlapping marks overwritten in the same order. A
    chunk of plant rows is at most a chunk of steps (or one shift's held-back rows)."""
    plant = close_shifts_plant
    whole = pd.concat(list(plant.chunks(10**9)), ignore_index=True)  # one simulator chunk
    steps = round(plant.rig_vehicle.transmission.shift_duration_s / 0.01)
    changes = np.flatnonzero(np.diff(whole.gear.to_numpy()) != 0) + 1
    assert len(changes) >= 10 and np.diff(changes).min() < steps + 10  # marks overlap
    assert (whole.dc_current_a < 0).any() and (whole.shift_phase == 3).any()
    parts = list(plant.chunks(chunk_steps))
    assert max(len(p) for p in parts) <= max(chunk_steps + 1, steps)
    got = pd.concat(parts, ignore_index=True)
    assert list(got.columns) == list(whole.columns) and len(got) == len(whole)
    for column in whole.columns:
        assert got[column].dtype == whole[column].dtype, column
        assert np.array_equal(got[column].to_numpy(), whole[column].to_numpy()), column
    assert np.array_equal(plant.frame.to_numpy(), whole.to_numpy())


def test_traffic_samples_the_plant_through_a_small_sliding_buffer(monkeypatch):
    """With a fast-running, offset clock and 3 ms jitter, windows of 0.7 s over plant
    chunks of 37 steps give the frames of a plant computed whole; the buffer holds a
    window's rows plus margins and a chunk, never the session's (6000 rows)."""
    from rigval.acquisition.virtual_rig import plant as plant_module
    from rigval.acquisition.virtual_rig import traffic as traffic_module

    config = replace(FAULTY, clock_drift_ppm=-3000.0, clock_offset_s=4.0)
    traffic = build_run("nedc", "general", None, config, START_NS, duration_s=60.0).traffic
    monkeypatch.setattr(plant_module, "CHUNK_STEPS", 10**9)
    want = RawFrames.concat(list(traffic.windows(1000.0)))
    held = []
    cover = traffic_module._PlantRows.cover

    def watched(rows, lo_rig_s, hi_rig_s):
        cover(rows, lo_rig_s, hi_rig_s)
        held.append(rows.columns["time_s"].size)

    monkeypatch.setattr(traffic_module._PlantRows, "cover", watched)
    monkeypatch.setattr(plant_module, "CHUNK_STEPS", 37)
    got = RawFrames.concat(list(traffic.windows(0.7)))
    for column in COLUMNS:
        np.testing.assert_array_equal(getattr(got, column), getattr(want, column),
                                      err_msg=column)
    margin_s = traffic_module.PLANT_MARGIN_S
    assert len(held) > 80 and max(held) <= (0.7 + 2 * margin_s + 0.1) / 0.01 + 37 + 2


def test_the_rig_out_and_live_paths_never_build_the_whole_plant_or_traffic(tmp_path,
                                                                             monkeypatch):
    """`rig --out`, `--rotate-s` and the live sender stream: neither Plant.frame nor
    Traffic.frames is asked for."""
    import can

    from rigval.acquisition.virtual_rig.live import send_traffic
    from rigval.acquisition.virtual_rig.plant import Plant
    from rigval.acquisition.virtual_rig.traffic import Traffic

    def whole(self):
        raise AssertionError("the whole session was built")

    monkeypatch.setattr(Plant, "frame", property(whole))
    monkeypatch.setattr(Traffic, "frames", property(whole))
    for extra in ([], ["--rotate-s", "8"]):
        out = tmp_path / f"r{len(extra)}.mcap"
        assert main(["rig", "--cycle", "udds", "--duration", "20", "--two-buses", "--quiet",
                     "--out", str(out), *extra]) == 0
    assert (tmp_path / "r0.mcap").exists() and (tmp_path / "r2-0003.mcap").exists()
    run = build_run("nedc", "general", None, RigConfig(), START_NS, duration_s=2.0)
    bus = can.Bus(interface="virtual", channel="test-no-whole", preserve_timestamps=True)
    try:
        stats = send_traffic([bus], run.traffic, speed=50.0)
    finally:
        bus.shutdown()
    assert stats.sent == run.traffic.stats["frames"] > 0
