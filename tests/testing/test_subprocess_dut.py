"""A code under test in another process (the example TCU as a SIL binary's stand-in) on
python-can's udp_multicast, inside a network namespace (never the real network): the
replay waits for its first frame, plays in real time and captures what it sends."""

import sys
from pathlib import Path

import pytest

from tests.namespaces import run_in_network_namespace

pytest_plugins = ["pytester"]

ROOT = Path(__file__).resolve().parents[2]

TEST = f'''
import subprocess, sys
from rigval.testing import assert_matches

RECORDING = {str(ROOT / "recordings" / "nedc-economic.mcap")!r}
TCU = {str(ROOT / "examples" / "tcu" / "tcu.py")!r}

def test_tcu_process(rig_replay):
    replay = rig_replay(RECORDING, start_s=56.0, end_s=68.0, interface="udp_multicast",
                        channel="239.74.163.9")
    tcu = subprocess.Popen([sys.executable, TCU, "--channel", replay.channel,
                            "--seconds", "60"])
    try:
        replay.run(ready_timeout_s=30)  # starts once the TCU has sent its first frame
    finally:
        tcu.terminate()
        tcu.wait()
    captured = replay.captured()
    assert len(captured) > 500  # 12 s of TCU_Status at 100 Hz, give or take the pacing
    # the recording's up-shift at 62.9 s, requested by the TCU process within 0.5 s
    assert_matches(captured, RECORDING, signals=["TargetGear"],
                   criteria={{"shifts": 0.5}})
'''


@pytest.mark.slow
def test_a_tcu_process_on_udp_multicast(pytester):
    pytester.makepyfile(test_sil=TEST)
    proc = run_in_network_namespace(f"{sys.executable} -m pytest -p no:cacheprovider -q",
                                    timeout_s=180, cwd=pytester.path)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert "1 passed" in proc.stdout
