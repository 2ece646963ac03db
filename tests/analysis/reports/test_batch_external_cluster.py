"""`rigval batch --scheduler` on an external Dask cluster: a real `dask scheduler` and one
`dask worker` on loopback, the worker in another directory, relative paths on the command
line. Every session must come out as it does from a local run."""

import json
import shutil
import subprocess
import sys
import time
from pathlib import Path

import pandas as pd
import pytest

from rigval.acquisition.virtual_rig import RigConfig, build_run, record_direct
from rigval.cli.main import main

LOOPBACK = "127.0.0.1"
START_TIMEOUT_S = 60.0
# name -> (cycle, schedule, rig seconds): short sessions keep the analyses quick
RECORDINGS = {"nedc-economic": ("nedc", "economic", 120.0), "udds-general": ("udds", "general", 100.0)}
CRITERIA = '[[criterion]]\nname = "rmsse"\nmetric = "j2951.rmsse_kmh"\nmax = 1.3\n'


@pytest.fixture(scope="module")
def small_recordings(tmp_path_factory) -> list[Path]:
    folder = tmp_path_factory.mktemp("recordings")
    return [record_direct(folder / f"{name}.mcap",
                          build_run(cycle, schedule, None, RigConfig(seed=2), duration_s=length),
                          decode=False)
            for name, (cycle, schedule, length) in RECORDINGS.items()]


def _dask(command: str, *args: str, cwd: Path) -> subprocess.Popen:
    """`python -m dask COMMAND`: this interpreter's Dask CLI (a venv's `dask` script may start
    another interpreter), its log in cwd/COMMAND.log."""
    log = open(cwd / f"{command}.log", "wb")  # noqa: SIM115 - the child writes it until it ends
    try:
        return subprocess.Popen([sys.executable, "-m", "dask", command, *args], cwd=cwd,
                                stdout=log, stderr=subprocess.STDOUT)
    finally:
        log.close()


def _scheduler_address(path: Path, process: subprocess.Popen) -> str:
    deadline = time.monotonic() + START_TIMEOUT_S
    while time.monotonic() < deadline and process.poll() is None:
        try:
            return json.loads(path.read_text())["address"]
        except (OSError, ValueError, KeyError):
            time.sleep(0.1)
    raise RuntimeError(f"dask scheduler did not start (exit {process.poll()}), see its log")


@pytest.fixture
def external_cluster(tmp_path):
    """The address of a scheduler and one one-thread worker, both on 127.0.0.1 only (random
    ports, no dashboard, HTTP endpoints on loopback too), the worker's cwd tmp_path/worker.
    Both processes are stopped however the test ends."""
    from distributed import Client

    sched_dir, worker_dir = tmp_path / "scheduler", tmp_path / "worker"
    sched_dir.mkdir()
    worker_dir.mkdir()
    loopback_only = ("--host", LOOPBACK, "--no-dashboard", "--dashboard-address", f"{LOOPBACK}:0")
    processes: list[subprocess.Popen] = []
    try:
        processes.append(_dask("scheduler", *loopback_only, "--port", "0", "--scheduler-file",
                               str(sched_dir / "scheduler.json"), cwd=sched_dir))
        address = _scheduler_address(sched_dir / "scheduler.json", processes[0])
        processes.append(_dask("worker", address, *loopback_only, "--nthreads", "1",
                               "--no-nanny", "--local-directory", str(worker_dir / "scratch"),
                               cwd=worker_dir))
        with Client(address, timeout="10s") as client:
            client.wait_for_workers(1, timeout=START_TIMEOUT_S)
        yield address, worker_dir
    finally:
        for process in reversed(processes):
            process.terminate()
        for process in processes:
            try:
                process.wait(timeout=10)
            except subprocess.TimeoutExpired:
                process.kill()
                process.wait()


def _report_figures(out: Path, session: str) -> dict:
    report = json.loads((out / session / "report.json").read_text())
    return {key: report[key] for key in ("verdict", "j2951", "energy", "signals", "shifts",
                                         "range_km", "time_offset_s", "drift_ppm")}


@pytest.mark.slow
def test_batch_on_an_external_cluster_takes_relative_paths(
    external_cluster, small_recordings, tmp_path, monkeypatch, capsys
):
    address, worker_dir = external_cluster
    run_dir = tmp_path / "run"
    (run_dir / "recs").mkdir(parents=True)
    for path in small_recordings:
        shutil.copy(path, run_dir / "recs" / path.name)
    (run_dir / "criteria.toml").write_text(CRITERIA)
    monkeypatch.chdir(run_dir)
    common = ["recs", "--criteria", "criteria.toml", "--quiet"]

    remote_code = main(["batch", *common, "--out", "remote", "--junit", "remote.xml",
                        "--scheduler", address])
    remote_said = capsys.readouterr().out
    local_code = main(["batch", *common, "--out", "local", "--junit", "local.xml",
                       "--workers", "1"])
    local_said = capsys.readouterr().out

    remote = pd.read_csv(run_dir / "remote" / "summary.csv")
    local = pd.read_csv(run_dir / "local" / "summary.csv")
    assert list(remote["session"]) == sorted(RECORDINGS)
    assert remote["error"].isna().all(), remote["error"].tolist()
    assert set(remote["status"]) <= {"PASS", "FAIL"}
    assert remote["recording"].tolist() == [str(run_dir.resolve() / "recs" / f"{n}.mcap")
                                            for n in sorted(RECORDINGS)]
    pd.testing.assert_frame_equal(remote.drop(columns="elapsed_s"),
                                  local.drop(columns="elapsed_s"))
    assert remote_code == local_code
    assert remote_said.replace("remote", "local") == local_said
    for session in RECORDINGS:
        assert _report_figures(run_dir / "remote", session) == _report_figures(
            run_dir / "local", session)
    assert (run_dir / "remote.xml").read_text().count("<testcase") == len(RECORDINGS)
    # the worker wrote the reports where the client asked, nothing into its own cwd
    assert sorted(p.name for p in worker_dir.iterdir()) == ["scratch", "worker.log"]
