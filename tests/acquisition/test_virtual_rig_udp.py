"""`rigval rig` and `rigval log` as separate processes over udp_multicast, inside a private
network namespace (nothing leaves the machine): every frame the rig sends is logged."""

import sys
from pathlib import Path

import pytest

from rigval.acquisition.recording_reader import read_metadata, read_raw
from tests.namespaces import run_in_network_namespace

RIGVAL = str(Path(sys.executable).with_name("rigval"))
GROUP = "239.74.163.2"  # IPv4: python-can's IPv6 default delivers nothing on a private lo


@pytest.mark.slow
def test_rig_to_logger_over_udp_multicast(tmp_path):
    out = tmp_path / "udp.mcap"
    script = (
        f"{RIGVAL} log --interface udp_multicast --channel {GROUP} --fd --dbc rig "
        f"--meta cycle=nedc --meta rig=virtual --out {out} --duration 90 --quiet & "
        "logger=$!; "
        f"until [ -s {out} ]; do sleep 0.2; done; sleep 1; "  # the logger's socket is open
        f"{RIGVAL} rig --interface udp_multicast --channel {GROUP} --cycle nedc "
        "--schedule general --duration 12 --speed 3 --error-rate 2 --quiet; "
        "sleep 1; kill -TERM $logger; wait $logger")  # SIGTERM: the logger drains and closes
    run = run_in_network_namespace(script, timeout_s=120)
    assert run.returncode == 0, run.stderr
    sent = int(run.stderr.split("rigval rig: ")[1].split(" frames sent")[0])
    frames = read_raw(out)
    assert len(frames) == sent > 5000
    assert int(frames.is_error.sum()) > 0 and int(frames.is_fd.sum()) > 0
    assert read_metadata(out)["session"]["rig"] == "virtual"
