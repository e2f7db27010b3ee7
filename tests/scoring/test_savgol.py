"""The Savitzky-Golay operators: scipy's filter as a matrix, bit for bit, kept in the user cache so that a
scoring process reads them without importing scipy.signal; a damaged cached copy is replaced."""

import os
import subprocess
import sys

import numpy as np
import pytest
from scipy.signal import savgol_filter

from navsim_lite.metrics import savgol
from navsim_lite.metrics.savgol import CACHE_FOLDER, savgol_operator


@pytest.fixture
def user_cache(tmp_path, monkeypatch):
    monkeypatch.setenv("NAVSIM_LITE_CACHE", str(tmp_path))
    savgol_operator.cache_clear()
    yield tmp_path / CACHE_FOLDER
    savgol_operator.cache_clear()


@pytest.mark.parametrize(
    ("samples", "window", "order", "interval"), [(41, 15, 1, 0.1), (41, 8, 0, 1.0), (5, 8, 2, 0.1)]
)
def test_the_operator_filters_as_scipy_does(user_cache, samples, window, order, interval):
    signals = np.random.default_rng(0).normal(size=(6, samples))
    operator = savgol_operator(samples, window, 2, order, interval)
    expected = savgol_filter(
        np.eye(samples), polyorder=2, window_length=min(window, samples), deriv=order, delta=interval, axis=-1
    )
    assert np.array_equal(operator, expected)
    assert np.allclose(
        signals @ operator,
        savgol_filter(signals, min(window, samples), 2, deriv=order, delta=interval, axis=-1),
        rtol=0,
        atol=1e-12,
    )
    assert not operator.flags.writeable


def test_a_cached_operator_is_read_without_scipy_signal(user_cache, tmp_path):
    computed = savgol_operator(41, 15, 2, 2, 0.1)
    assert len(list(user_cache.glob("*.npy"))) == 1
    probe = (
        "import sys; from navsim_lite.metrics.savgol import savgol_operator; "
        "import numpy as np; op = savgol_operator(41, 15, 2, 2, 0.1); "
        "np.save(sys.argv[1], op); print('scipy.signal' in sys.modules)"
    )
    out = subprocess.run(
        [sys.executable, "-c", probe, str(tmp_path / "read.npy")],
        capture_output=True, text=True, check=True, env=dict(os.environ),
    )  # fmt: skip
    assert out.stdout.strip() == "False"
    assert np.array_equal(np.load(tmp_path / "read.npy"), computed)


def test_a_damaged_cached_operator_is_computed_again_and_replaced(user_cache, monkeypatch):
    expected = savgol_operator(41, 15, 2, 1, 0.1)
    (path,) = user_cache.glob("*.npy")
    for damage in (b"not an array", np.zeros((3, 3)).tobytes()):
        path.write_bytes(damage)
        savgol_operator.cache_clear()
        assert np.array_equal(savgol_operator(41, 15, 2, 1, 0.1), expected)
        assert np.array_equal(np.load(path), expected)
    np.save(path, np.full((41, 41), np.nan))
    savgol_operator.cache_clear()
    assert np.array_equal(savgol_operator(41, 15, 2, 1, 0.1), expected)
    calls = []
    monkeypatch.setattr(savgol, "_computed", lambda *args: calls.append(args))
    savgol_operator.cache_clear()
    savgol_operator(41, 15, 2, 1, 0.1)
    assert not calls  # the replaced copy is read, not computed
