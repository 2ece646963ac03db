"""Run a shell script inside a private network namespace with multicast routed over `lo`:
udp_multicast test traffic never leaves the machine."""

import shutil
import subprocess

import pytest

NAMESPACE = ["unshare", "--net", "--map-root-user"]
LOOPBACK_MULTICAST = "ip link set lo up; ip route add 224.0.0.0/4 dev lo; "


def namespace_unavailable() -> str | None:
    """Why a private network namespace cannot be made here, or None when it can."""
    if not shutil.which("unshare"):
        return "unshare not found"
    try:
        probe = subprocess.run([*NAMESPACE, "true"], capture_output=True, timeout=10)
    except (OSError, subprocess.TimeoutExpired) as exc:
        return f"unshare unavailable: {exc}"
    return None if probe.returncode == 0 else f"unshare failed: {probe.stderr.decode().strip()}"


def run_in_namespace(script: str, timeout_s: float = 60.0, **kwargs
                     ) -> subprocess.CompletedProcess:
    """`bash -c script` in a fresh network namespace (skips the test where none can be made)."""
    reason = namespace_unavailable()
    if reason:
        pytest.skip(f"needs a private network namespace for udp_multicast: {reason}")
    return subprocess.run([*NAMESPACE, "bash", "-c", LOOPBACK_MULTICAST + script],
                          capture_output=True, text=True, timeout=timeout_s, check=False,
                          **kwargs)
