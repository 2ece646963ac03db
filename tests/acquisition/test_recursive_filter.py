"""The rig's compiled recursive filters are scipy.signal.lfilter's bit for bit (whole and
chunked, with the state carried), and the rig's live run (the demo's path, variation
included) imports no scipy.signal."""

import json
import subprocess
import sys

import numpy as np
import pytest
import scipy.signal

from rigval.acquisition.virtual_rig.plant import INVERTER_THERMAL, _FirstOrder
from rigval.acquisition.virtual_rig.recursive_filter import lfilter


def _same_bits(a: np.ndarray, b: np.ndarray) -> bool:
    return a.dtype == b.dtype and a.shape == b.shape and a.tobytes() == b.tobytes()


@pytest.mark.parametrize("seed", range(40))
def test_random_filters_match_scipy_bit_for_bit(seed):
    rng = np.random.default_rng(seed)
    b = rng.standard_normal(rng.integers(1, 5))
    a = np.concatenate([[rng.choice([1.0, rng.uniform(0.5, 3.0)])],
                        0.3 * rng.standard_normal(rng.integers(1, 4))])
    x = rng.standard_normal(int(rng.integers(1, 400))) * 10.0 ** rng.uniform(-3, 5)
    assert _same_bits(lfilter(b, a, x), scipy.signal.lfilter(b, a, x))
    zi = rng.standard_normal(max(a.size, b.size) - 1)
    (y, zf), (y_ref, zf_ref) = lfilter(b, a, x, zi=zi), scipy.signal.lfilter(b, a, x, zi=zi)
    assert _same_bits(y, y_ref) and _same_bits(zf, zf_ref)
    assert not np.array_equal(zi, zf)  # the state is returned, not the one passed in


def test_the_rigs_two_filters_chunked_are_the_whole_trace_bit_for_bit():
    """The inverter's first-order lag (fed chunk by chunk) and the pedal wander's two lags,
    the zero terms (0 x, -0.0 inputs) included."""
    rng = np.random.default_rng(7)
    loss = np.abs(rng.standard_normal(10_000)) * 3e3
    loss[100:200] = 0.0
    loss[200:210] = -0.0
    inverter = _FirstOrder(0.01, *INVERTER_THERMAL)
    chunked = np.concatenate([inverter(part) for part in np.split(loss, [1, 777, 3000, 9999])])
    first = _FirstOrder(0.01, *INVERTER_THERMAL)
    whole = scipy.signal.lfilter(first.b, first.a, loss)
    assert np.array_equal(chunked, whole) and _same_bits(chunked, whole)
    a = np.exp(-0.1 / 10.0)
    white = rng.standard_normal(5000)
    white[:50] = -0.0
    wander = [1.0], [1.0, -2.0 * a, a * a]
    assert _same_bits(lfilter(*wander, white), scipy.signal.lfilter(*wander, white))


def test_a_filter_scipy_would_run_as_a_convolution_is_refused():
    with pytest.raises(ValueError, match="recursive"):
        lfilter([1.0, 0.5], [1.0], np.ones(3))
    with pytest.raises(ValueError, match="recursive"):
        lfilter([1.0], [0.0, 1.0], np.ones(3))


def test_the_live_rig_run_imports_no_scipy_signal(tmp_path):
    """As `rigval demo` runs it: the CLI's imports, a seeded rig (the pedal wander) on a short
    cycle logged live over the virtual bus."""
    code = (
        "import json, sys, time\nimport rigval.cli\n"
        "from rigval.acquisition.virtual_rig import build_run\n"
        "from rigval.acquisition.virtual_rig.live import log_rig_run\n"
        "from rigval.acquisition.virtual_rig.variation import draw_variation\n"
        "from rigval.sims.cycles import Cycle, load_cycle\n"
        "u = load_cycle('udds')\n"
        "run = build_run(Cycle('short', u.time_s[:60], u.speed_mps[:60]), 'economic',"
        " variation=draw_variation(3))\n"
        "files, stats, got = log_rig_run(run, 'rig.mcap', 'no-scipy-probe', 1000.0)\n"
        "print(json.dumps([got, stats.sent, 'scipy.signal' in sys.modules]))")
    done = subprocess.run([sys.executable, "-c", code], cwd=tmp_path, capture_output=True,
                          text=True, check=True, timeout=120)
    received, sent, scipy_signal = json.loads(done.stdout.strip().splitlines()[-1])
    assert received == sent > 0
    assert scipy_signal is False
