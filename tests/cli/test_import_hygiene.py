"""A command imports only what it uses: `rigval --help` and `rigval info` load no plotting,
Rerun, Dask or scipy.signal; the analysis and its reports load no scipy.signal; python-can
under the CLI comes without asammdf (and sympy) until an MF4 reader or writer is made, and
reading a recording's signals loads no python-can (cantools' tester runs when first used),
nor an ISO/TS 18571 rating (numba) scipy.linalg until it is used."""

import json
import subprocess
import sys
from pathlib import Path

import pytest

FIXTURE = Path(__file__).resolve().parents[2] / "recordings" / "udds-economic.mcap"
HEAVY = ("matplotlib", "rerun", "dask", "scipy.signal", "asammdf", "sympy", "pint")


def _loaded_after(code: str, cwd: Path) -> dict:
    """Run `code` in a fresh interpreter; {module: imported?} for HEAVY, plus what code put
    in the dict `extra`."""
    probe = (f"import json, sys\nextra = {{}}\n{code}\n"
             f"print(json.dumps({{**{{m: m in sys.modules for m in {HEAVY!r}}}, **extra}}))")
    done = subprocess.run([sys.executable, "-c", probe], cwd=cwd, capture_output=True,
                          text=True, check=True)
    return json.loads(done.stdout.strip().splitlines()[-1])


@pytest.mark.parametrize("argv", [["--help"], ["info", str(FIXTURE)]])
def test_help_and_info_load_no_heavy_library(tmp_path, argv):
    code = ("import contextlib, io\nimport rigval.cli.main as m\n"
            "with contextlib.redirect_stdout(io.StringIO()):\n"
            f"    try:\n        extra['code'] = m.main({argv!r})\n"
            "    except SystemExit as exc:\n        extra['code'] = exc.code")
    loaded = _loaded_after(code, tmp_path)
    assert loaded.pop("code") == 0
    assert not any(loaded.values()), [m for m, v in loaded.items() if v]


def test_analysis_and_reports_load_no_scipy_signal(tmp_path):
    code = ("import rigval.cli, rigval.analysis.pipeline, rigval.analysis.reports\n"
            "import rigval.analysis.reports.plots, rigval.analysis.reports.html_report")
    loaded = _loaded_after(code, tmp_path)
    assert not loaded["scipy.signal"] and not loaded["asammdf"] and not loaded["sympy"]


def test_mf4_reader_and_writer_still_work_under_the_cli(tmp_path):
    """The deferred asammdf comes in when python-can's MF4 writer is made; the file reads back."""
    code = ("import rigval.cli, can\n"
            "extra['before'] = 'asammdf' in sys.modules\n"
            "writer = can.Logger('x.mf4')\n"
            "for i in range(5):\n"
            "    writer.on_message_received(can.Message(timestamp=1.0 + i, arbitration_id=0x101,"
            " data=bytes([i] * 8), is_extended_id=False))\n"
            "writer.stop()\n"
            "got = list(can.LogReader('x.mf4'))\n"
            "extra['ids'] = [m.arbitration_id for m in got]\n"
            "extra['data'] = [list(m.data) for m in got]")
    loaded = _loaded_after(code, tmp_path)
    assert loaded["before"] is False and loaded["asammdf"] is True
    assert loaded["ids"] == [0x101] * 5
    assert loaded["data"] == [[i] * 8 for i in range(5)]


def test_reading_signals_loads_no_python_can_under_the_cli(tmp_path):
    code = ("import rigval.cli\nfrom rigval.analysis.rig_signals import read_rig_signals\n"
            f"raster, _, _ = read_rig_signals([{str(FIXTURE)!r}], [])\n"
            "extra['signals'] = len(raster.columns)\n"
            "extra['can'] = 'can' in sys.modules\n"
            "import cantools\n"
            "extra['tester'] = cantools.tester.Tester.__name__\n"
            "extra['can_then'] = 'can' in sys.modules")
    loaded = _loaded_after(code, tmp_path)
    assert loaded["signals"] > 5 and loaded["can"] is False
    assert loaded["tester"] == "Tester" and loaded["can_then"] is True
    assert not loaded["asammdf"]


def test_a_compiled_rating_loads_scipy_linalg_only_when_used(tmp_path):
    code = ("import rigval.cli\nimport numpy as np\n"
            "from rigval.analysis.iso18571 import iso18571\n"
            "x = np.sin(np.arange(400) / 20.0)\n"
            "extra['overall'] = iso18571(np.arange(400) * 0.1, x, x).overall\n"
            "extra['linalg'] = 'scipy.linalg._basic' in sys.modules\n"
            "import scipy.linalg\n"
            "extra['solved'] = scipy.linalg.solve(np.eye(2) * 2, np.ones(2)).tolist()")
    loaded = _loaded_after(code, tmp_path)
    assert loaded["overall"] == 1.0 and loaded["linalg"] is False
    assert loaded["solved"] == [0.5, 0.5]
