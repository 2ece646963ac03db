"""The pytest plugin as users use it: a temp project, a pytest run, the outcomes asserted
(pytester). The recording is the NEDC fixture's first seconds."""

import json
import re
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest

import rigval.testing.comparison  # noqa: F401 - loaded before pytester snapshots sys.modules
import rigval.testing.replay  # noqa: F401
from rigval.acquisition.session_files import open_session
from rigval.testing.signals import session_frames

pytest_plugins = ["pytester"]

RECORDING = Path(__file__).resolve().parents[2] / "recordings" / "nedc-economic.mcap"
DRIVER_ID = 769  # VCU_Driver: VehicleSpeed, AccelPedal

# The code under test of the temp projects: echoes every VCU_Driver frame back as
# VCU_Driver, its VehicleSpeed scaled by SCALE (1 = unchanged), and counts what it read.
DUT = f'''
import os
import can

RECORDING = {str(RECORDING)!r}
SCALE = float(os.environ.get("DUT_SCALE", "1"))


class Echo:
    def __init__(self, bus):
        self.bus, self.seen = bus, []
        bus.set_filters([{{"can_id": {DRIVER_ID}, "can_mask": 0x7FF, "extended": False}}])

    def step(self, t):
        while (msg := self.bus.recv(0)) is not None:
            self.seen.append(msg)
            raw = int.from_bytes(msg.data, "little")
            speed = (raw >> 36) & 0xFFFF
            raw = (raw & ~(0xFFFF << 36)) | (min(int(speed * SCALE), 0xFFFF) << 36)
            self.bus.send(can.Message(arbitration_id={DRIVER_ID}, is_extended_id=False,
                                      data=raw.to_bytes(8, "little")))
'''


def _window_frames(end_s: float, ids=None):
    frames = session_frames(open_session(RECORDING))
    t = (frames.timestamp_ns - frames.timestamp_ns[0]) / 1e9
    keep = t <= end_s
    if ids is not None:
        keep &= np.isin(frames.arbitration_id, ids)
    return frames.take(keep)


@pytest.fixture
def project(pytester):
    pytester.makepyfile(dut=DUT)
    return pytester


def test_lockstep_twice_captures_the_same_bytes(project):
    project.makepyfile(test_det='''
        import shutil
        import pytest
        from dut import Echo, RECORDING

        @pytest.mark.parametrize("run", [1, 2])
        def test_capture(rig_replay, run):
            replay = rig_replay(RECORDING, lockstep=True, end_s=8.0)
            dut = Echo(replay.bus)
            replay.run(dut.step)
            captured = replay.captured()
            assert len(captured) == len(dut.seen) > 0
            shutil.copyfile(captured.path, f"run{run}.mcap")
    ''')
    project.runpytest("-p", "no:cacheprovider").assert_outcomes(passed=2)
    one, two = (project.path / "run1.mcap").read_bytes(), (project.path / "run2.mcap").read_bytes()
    assert one == two
    # what the echo sent, frame by frame, on the replay clock: each recorded VCU_Driver
    # frame comes back at the first 10 ms step at or after it
    captured = session_frames(open_session(project.path / "run1.mcap"))
    recorded = _window_frames(8.0, [DRIVER_ID])
    assert len(captured) == len(recorded)
    assert np.array_equal(captured.data, recorded.data[:, :8])
    t0 = session_frames(open_session(RECORDING)).timestamp_ns[0]
    step_ns = 10_000_000
    due = t0 + -((t0 - recorded.timestamp_ns) // step_ns) * step_ns
    # python-can's epoch-seconds float holds the step time to ~0.24 us
    assert np.abs(captured.timestamp_ns - due).max() < 1000


def test_no_frame_is_lost_at_the_start(project):
    """The code under test starts reading late (real time), or opens its own bus on the
    replay's channel late and says so with `ready`: it still gets the first frame."""
    frames = _window_frames(1.0)
    project.makepyfile(test_start=f'''
        import threading, time
        import can
        from dut import RECORDING

        def test_reads_late(rig_replay):
            replay = rig_replay(RECORDING, speed=4.0, end_s=1.0)
            time.sleep(0.3)  # nothing read yet, the frames wait on the private channel
            replay.run()
            got = list(iter(lambda: replay.bus.recv(0), None))
            assert len(got) == {len(frames)}
            assert (got[0].arbitration_id, bytes(got[0].data)) == (
                {int(frames.arbitration_id[0])}, {frames.data[0, :frames.length[0]].tobytes()!r})

        def test_opens_its_bus_late(rig_replay):
            replay = rig_replay(RECORDING, speed=4.0, end_s=1.0)
            late = {{}}
            threading.Timer(0.3, lambda: late.update(
                bus=can.Bus(interface="virtual", channel=replay.channel))).start()
            replay.run(ready=lambda: "bus" in late)
            got = list(iter(lambda: late["bus"].recv(0), None))
            late["bus"].shutdown()
            assert len(got) == {len(frames)}
            assert got[0].arbitration_id == {int(frames.arbitration_id[0])}
    ''')
    project.runpytest("-p", "no:cacheprovider").assert_outcomes(passed=2)


def test_a_failing_comparison_names_signal_metric_limit_and_worst_point(project, monkeypatch):
    project.makepyfile(test_cmp='''
        from rigval.testing import assert_matches
        from dut import Echo, RECORDING

        def test_speed(rig_replay):
            replay = rig_replay(RECORDING, lockstep=True, end_s=20.0)
            dut = Echo(replay.bus)
            replay.run(dut.step)
            assert_matches(replay.captured(), RECORDING, signals=["VehicleSpeed"],
                           criteria={"VehicleSpeed": {"max_abs_error": {"abs": 0.5, "rel": 0.01}}})
    ''')
    monkeypatch.setenv("DUT_SCALE", "1.1")
    result = project.runpytest("-p", "no:cacheprovider", "--junitxml=junit.xml",
                               "-o", "junit_family=xunit1")
    result.assert_outcomes(failed=1)
    result.stdout.fnmatch_lines([
        "*1 of 1 signal(s) do not match the reference*: VehicleSpeed",
        "*VehicleSpeed: max_abs_error: |error| up to * sample(s) outside (limit: |actual - "
        "reference| <= 0.5 + 0.01 x |reference|); worst at t = * s: actual *, reference *",
        "*report: *report.html",
    ])
    line = next(x for x in result.outlines if "worst at t =" in x)
    t_s, actual, reference = map(float, re.search(
        r"worst at t = (\S+) s: actual (\S+), reference (\S+)", line).groups())
    # the worst point is one the echo scaled: 1.1 x a recorded speed, outside the limit
    speeds = _window_frames(20.0, [DRIVER_ID])
    recorded = ((speeds.data[:, :8].copy().view("<u8")[:, 0] >> np.uint64(36))
                & np.uint64(0xFFFF)) * 0.01
    assert np.isclose(recorded, reference).any() and 0 < t_s <= 20.0
    assert np.isclose(recorded * 1.1, actual, atol=0.011).any()
    assert abs(actual - reference) > 0.5 + 0.01 * reference
    props = {p.get("name"): p.get("value")
             for p in ET.parse(project.path / "junit.xml").iter("property")}
    report = Path(props["rigval_report"])
    assert report.name == "report.html" and "FAIL" in report.read_text()
    assert report.with_suffix(".rrd").stat().st_size > 0


def test_update_refs_writes_the_references_asked_for(project, monkeypatch):
    project.makepyfile(test_ref='''
        from rigval.testing import assert_matches
        from dut import Echo, RECORDING

        def test_echo(rig_replay, rigval_reference):
            replay = rig_replay(RECORDING, lockstep=True, end_s=5.0)
            dut = Echo(replay.bus)
            replay.run(dut.step)
            assert_matches(replay.captured(), rigval_reference("echo"))
    ''')
    missing = project.runpytest("-p", "no:cacheprovider")
    missing.assert_outcomes(failed=1)
    missing.stdout.fnmatch_lines(["*references/echo.mcap does not exist: run pytest "
                                  "--rigval-update-refs*"])
    update = project.runpytest("-p", "no:cacheprovider", "--rigval-update-refs")
    update.assert_outcomes(passed=1)
    update.stdout.fnmatch_lines(["*rigval: 1 reference(s) rewritten*", "*references/echo.mcap"])
    manifest = json.loads((project.path / "references" / "echo.manifest.json").read_text())
    assert set(manifest["inputs"]) == {RECORDING.name}
    assert len(manifest["inputs"][RECORDING.name]) == 64 and manifest["rigval_version"]
    project.runpytest("-p", "no:cacheprovider").assert_outcomes(passed=1)
    monkeypatch.setenv("DUT_SCALE", "2")
    changed = project.runpytest("-p", "no:cacheprovider")
    changed.assert_outcomes(failed=1)
    changed.stdout.fnmatch_lines(["*VehicleSpeed: max_abs_error:*"])
