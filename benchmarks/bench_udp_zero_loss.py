"""udp_zero_loss: frames lost at 50,000 frames/s for 60 s from a sender process to the
`rigval log` process over python-can's udp_multicast, inside a private network namespace
(`unshare --net`; nothing leaves the machine). Goal: 0 lost.

As root the namespace is made without a user namespace (`--map-root-user` only otherwise), so
the logger keeps CAP_NET_ADMIN and gets the 32 MiB socket receive buffer it asks for, as it
would logging as root on a rig PC; capped by net.core.rmem_max (4 MiB by default) a stall
of ~0.1 s loses frames. `receive_buffer_mib` says which one the run had.

Each frame carries a sequence number; lost = sent - distinct sequence numbers recorded.
RIGVAL_UDP_BENCH_S overrides the 60 s (for a quick look).
"""

import os
import re
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy as np

from rigval.acquisition.bus_receiver import RECEIVE_BUFFER_BYTES
from rigval.acquisition.recording_reader import read_raw

RATE_HZ = 50_000
GROUP = "239.74.163.2"  # IPv4: python-can's IPv6 default delivers nothing on a netns loopback
ROOT = Path(__file__).resolve().parents[1]


def run() -> dict:
    seconds = float(os.environ.get("RIGVAL_UDP_BENCH_S", "60"))
    count = int(RATE_HZ * seconds)
    if not shutil.which("unshare"):
        return {"sent": 0, "lost": None, "seconds": 0, "skipped": "unshare not found",
                "meets_goal": False}
    with tempfile.TemporaryDirectory() as tmp:
        out = Path(tmp) / "udp.mcap"
        py = sys.executable
        script = (
            "set -e; ip link set lo up; ip route add 224.0.0.0/4 dev lo; "
            f"{py} -m rigval.cli.main log --interface udp_multicast --channel {GROUP} "
            f"--bus-name udp --out {out} --duration {seconds + 8} --quiet & L=$!; "
            f"{py} -m rigval.acquisition.traffic_sender --interface udp_multicast --channel {GROUP} "
            f"--count {count} --rate {RATE_HZ} --start-delay 4; wait $L")
        namespace = ["unshare", "--net"] + ([] if os.geteuid() == 0 else ["--map-root-user"])
        proc = subprocess.run([*namespace, "bash", "-c", script],
                              capture_output=True, text=True, cwd=ROOT,
                              env={**os.environ, "PYTHONPATH": str(ROOT)},
                              timeout=seconds + 120)
        if proc.returncode != 0:
            return {"sent": count, "lost": None, "seconds": seconds, "meets_goal": False,
                    "error": proc.stderr.strip().splitlines()[-1:]}
        sent_line = [ln for ln in proc.stdout.splitlines() if ln.startswith("sent ")][-1]
        send_seconds = float(sent_line.split()[2])
        frames = read_raw(out)
        seq = frames.data[:, :4].copy().view("<u4").ravel()
        distinct = np.unique(seq).size
        lost = count - distinct
        capped = re.search(r"capped the receive buffer at ([0-9.]+) MiB", proc.stderr)
        return {
            "sent": count,
            "lost": int(lost),
            "duplicated": int(seq.size - distinct),
            "seconds": round(send_seconds, 2),
            "achieved_rate_hz": round(count / send_seconds),
            "receive_buffer_mib": float(capped.group(1)) if capped else
            RECEIVE_BUFFER_BYTES / 2**20,
            "goal": f"0 lost at {RATE_HZ} frames/s for {seconds:g} s",
            "meets_goal": lost == 0 and send_seconds <= seconds * 1.05,
        }
