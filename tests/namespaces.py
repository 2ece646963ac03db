"""Shell scripts in private namespaces, so tests touch nothing outside them: udp_multicast
traffic routed over a private `lo`, and a small tmpfs standing in for a full disk."""

import shutil
import subprocess
from pathlib import Path

import pytest

USER = ["--map-root-user"]  # root inside, so `ip` and `mount` work without privileges
LOOPBACK_MULTICAST = "ip link set lo up && ip route add 224.0.0.0/4 dev lo || exit 1; "
MOUNT_REFUSED = 97  # the script's exit code when the tmpfs cannot be mounted


def _unavailable(kind: str) -> str | None:
    """Why `unshare --kind` cannot run here, or None when it can."""
    if not shutil.which("unshare"):
        return "unshare not found"
    try:
        probe = subprocess.run(["unshare", f"--{kind}", *USER, "true"], capture_output=True,
                               timeout=10)
    except (OSError, subprocess.TimeoutExpired) as exc:
        return f"unshare unavailable: {exc}"
    return None if probe.returncode == 0 else f"unshare failed: {probe.stderr.decode().strip()}"


def _run(kind: str, script: str, timeout_s: float, **kwargs) -> subprocess.CompletedProcess:
    reason = _unavailable(kind)
    if reason:
        pytest.skip(f"needs a private {kind} namespace: {reason}")
    return subprocess.run(["unshare", f"--{kind}", *USER, "bash", "-c", script],
                          capture_output=True, text=True, timeout=timeout_s, check=False,
                          **kwargs)


def run_in_network_namespace(script: str, timeout_s: float = 60.0, **kwargs
                             ) -> subprocess.CompletedProcess:
    """`bash -c script` in a fresh network namespace with multicast on `lo` (skips the test
    where none can be made)."""
    return _run("net", LOOPBACK_MULTICAST + script, timeout_s, **kwargs)


def run_on_small_disk(command: str, disk: Path, size: str, keep: Path,
                      timeout_s: float = 120.0, **kwargs) -> subprocess.CompletedProcess:
    """`command` with a tmpfs of `size` (e.g. "1m") mounted at `disk` in a private mount
    namespace; what it wrote there is copied to `keep` before the mount goes away. Skips the
    test where the tmpfs cannot be mounted."""
    disk.mkdir(parents=True, exist_ok=True)
    keep.mkdir(parents=True, exist_ok=True)
    script = (f"mount -t tmpfs -o size={size} tmpfs {disk} || exit {MOUNT_REFUSED}; "
              f"{command}; rc=$?; cp -a {disk}/. {keep}/; exit $rc")
    proc = _run("mount", script, timeout_s, **kwargs)
    if proc.returncode == MOUNT_REFUSED:
        pytest.skip(f"cannot mount a tmpfs: {proc.stderr.strip()}")
    return proc
