"""Replay directly: a session of two buses (one python-can bus each), the window and the
lockstep clock, and one-line errors for bad arguments."""

from pathlib import Path

import can
import numpy as np
import pytest

from rigval.acquisition.session_files import open_session
from rigval.base.errors import RigvalError
from rigval.testing import Replay
from rigval.testing.signals import session_frames

RECORDINGS = Path(__file__).resolve().parents[2] / "recordings"
ROTATED = RECORDINGS / "ece3-pt-dyno"  # one session, four segments, buses pt and dyno
ECHO_DBC = """VERSION ""
BS_:
BU_: DUT
BO_ 1963 DUT_Step: 1 DUT
 SG_ StepNo : 0|8@1+ (1,0) [0|255] "" Vector__XXX
"""


def test_a_session_of_two_buses_gives_a_bus_each(tmp_path):
    replay = Replay(ROTATED, out_dir=tmp_path, lockstep=True, start_s=1.0, end_s=2.0)
    assert set(replay.bus) == {"pt", "dyno"} and replay.channel["pt"] != replay.channel["dyno"]
    got = {name: [] for name in replay.bus}
    steps = []

    def step(t):
        steps.append(t)
        for name, bus in replay.bus.items():
            got[name] += iter(lambda b=bus: b.recv(0), None)
        replay.bus["dyno"].send(can.Message(arbitration_id=0x7AB, is_extended_id=False,
                                            data=bytes([len(steps) % 256])))

    replay.run(step)
    frames = session_frames(open_session(ROTATED))
    t = (frames.timestamp_ns - frames.timestamp_ns[0]) / 1e9
    window = frames.take((t >= 1.0) & (t <= 2.0))
    for name in ("pt", "dyno"):
        mine = window.take(window.bus == window.bus_names.index(name))
        assert [m.arbitration_id for m in got[name]] == mine.arbitration_id.tolist()
    assert steps[0] == 1.0 and steps[-1] == pytest.approx(2.0)
    assert np.allclose(np.diff(steps), 0.01)
    captured = replay.captured()
    assert captured.frames.bus_names == ["dyno"] and len(captured) == len(steps)
    # decoded with a DBC given for it (the session's has no message 0x7AB)
    t_s, step_no = captured.signals(dbc=ECHO_DBC)["StepNo"]
    assert step_no.tolist() == [k % 256 for k in range(1, len(steps) + 1)]
    assert np.allclose(t_s - captured.origin_s, steps)
    replay.close()


@pytest.mark.parametrize(("kwargs", "error"), [
    ({"buses": ["pt"]}, r"no bus 'pt' \(recorded: rig\)"),
    ({"speed": 0}, "speed must be > 0"),
    ({"start_s": 5, "end_s": 5}, r"end_s \(5\) must be after start_s \(5\)"),
    ({"interface": "udp_multicast"}, "interface 'udp_multicast' needs channel="),
])
def test_bad_arguments_are_one_line_errors(tmp_path, kwargs, error):
    with pytest.raises(RigvalError, match=error):
        Replay(RECORDINGS / "nedc-economic.mcap", out_dir=tmp_path, **kwargs)


def test_lockstep_needs_a_step_and_plays_once(tmp_path):
    replay = Replay(RECORDINGS / "nedc-economic.mcap", out_dir=tmp_path, lockstep=True,
                    end_s=0.1)
    with pytest.raises(RigvalError, match="captured\\(\\) before run\\(\\)"):
        replay.captured()
    with pytest.raises(RigvalError, match="run\\(step\\) needs the step function"):
        replay.run()
    with pytest.raises(RigvalError, match="a Replay plays once"):
        replay.run(lambda t: None)
    replay.close()
