"""rigval installs one top-level name: the design's folders import as rigval.acquisition etc."""

import shutil
import subprocess
import sys
import tomllib
import zipfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]


def _run(code: str, cwd: Path) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-c", code], cwd=cwd, capture_output=True, text=True)


def test_only_the_rigval_namespace_is_importable_outside_the_tree(tmp_path):
    for bare in ("acquisition", "analysis", "sims"):
        proc = _run(f"import {bare}", tmp_path)
        assert proc.returncode != 0 and f"No module named '{bare}'" in proc.stderr
    proc = _run("import rigval.acquisition.recording_reader as r, rigval.analysis.pipeline, "
                "rigval.sims.simulate; print(r.__name__)", tmp_path)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.strip() == "rigval.acquisition.recording_reader"
    cli = subprocess.run([sys.executable, "-m", "rigval.cli.main", "--help"], cwd=tmp_path,
                         capture_output=True, text=True)
    assert cli.returncode == 0 and "rigval demo" in cli.stdout


def test_python_can_finds_the_mcap_plugin(tmp_path):
    """`python -m can.logger -f x.mcap` and can.LogReader reach the plugin by its one name."""
    proc = _run("import can\n"
                "with can.Logger('x.mcap') as w:\n"
                "    print(type(w).__module__)\n"
                "    w.on_message_received(can.Message(arbitration_id=0x123, data=b'ab', timestamp=1.5))\n"
                "m = list(can.LogReader('x.mcap'))\n"
                "print(len(m), hex(m[0].arbitration_id), bytes(m[0].data))", tmp_path)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.splitlines() == ["rigval.acquisition.python_can_io", "1 0x123 b'ab'"]


def test_pyproject_lists_every_package():
    config = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]
    listed = set(config["packages"])
    on_disk = set()
    for name, folder in config["package-dir"].items():
        for init in (ROOT / folder).rglob("__init__.py"):
            rel = init.parent.relative_to(ROOT / folder).parts
            on_disk.add(".".join([name, *rel]))
    assert on_disk <= listed


def test_a_regular_wheel_holds_only_rigval(tmp_path):
    """Built from a copy of the tree, so setuptools' build/ never lands in the checkout."""
    source = tmp_path / "src"
    shutil.copytree(ROOT, source, ignore=shutil.ignore_patterns(
        ".git", ".venv", ".mcapjs", "build", "*.egg-info", "__pycache__", "recordings", "tests"))
    proc = subprocess.run([sys.executable, "-m", "pip", "wheel", "--no-deps", "--no-build-isolation",
                           "-q", "-w", str(tmp_path), str(source)], capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr[-2000:]
    wheel = next(tmp_path.glob("rigval-*.whl"))
    names = zipfile.ZipFile(wheel).namelist()
    tops = {n.split("/")[0] for n in names if not n.split("/")[0].endswith(".dist-info")}
    assert tops == {"rigval"}
    for data in ("rigval/acquisition/dbc/rig.dbc", "rigval/sims/vehicles/c70gb.toml",
                 "rigval/sims/cycles/udds.csv", "rigval/analysis/reports/default_criteria.toml"):
        assert data in names
