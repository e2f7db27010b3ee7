"""The compiled kernels of the warm scoring path against the numpy forms they replace, bit for bit on
random inputs (the scores' parity with NAVSIM rests on the numpy forms' rounding)."""

import numpy as np
import pytest

from navsim_lite.metrics import ddc


def _numpy_windows(centres, mask, horizon):
    """DDC's window sums as numpy writes them: norms of the displacements, zeroed outside the mask, and
    one ``np.sum`` per window."""
    progress = np.zeros(mask.shape)
    progress[:, 1:] = np.linalg.norm(centres[:, 1:] - centres[:, :-1], axis=-1)
    progress[~mask] = 0.0
    return np.stack(
        [progress[:, max(0, t - horizon) : t + 1].sum(axis=-1) for t in range(mask.shape[1])], axis=-1
    )


@pytest.mark.parametrize("horizon", [1, 7, 10, 20, 200])
def test_ddc_windows_add_as_numpy_sums(horizon):
    rng = np.random.default_rng(horizon)
    num_rows, num_steps = 64, 301
    # UTM-like positions with steps of a few centimetres to metres, so that rounding matters
    steps = rng.normal(size=(num_rows, num_steps, 2)) * 10 ** rng.uniform(-2, 0.5, (num_rows, 1, 1))
    centres = np.array([664_210.123, 3_997_345.678]) + np.cumsum(steps, axis=1)
    mask = rng.random((num_rows, num_steps)) < rng.random((num_rows, 1))
    mask[:4] = False
    # the kernel reads the strided views the scorer passes (centres of the coords, flags of the areas)
    coords = np.repeat(centres[:, :, None], 5, axis=2)
    areas = np.repeat(mask[..., None], 3, axis=-1)
    windows = ddc.oncoming_progress_windows(coords[:, :, 4], areas, 1.0 / horizon)
    assert int(1.0 / (1.0 / horizon)) == horizon
    expected = _numpy_windows(centres, mask, horizon)
    assert windows.tobytes() == expected.tobytes()
    assert not windows[:4].any() and windows[4:].any()


def test_pairwise_sum_is_numpys_on_every_length():
    rng = np.random.default_rng(0)
    for num in [*range(1, 140), 255, 256, 257, 1031]:
        values = rng.random(num) * 10 ** rng.uniform(-3, 3, num)
        assert ddc._numpy_sum(values) == values.sum(), num
