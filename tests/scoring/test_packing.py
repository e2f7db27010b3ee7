"""Packing scenes for batched scoring: padded concatenation and result splits."""

import numpy as np
import pytest

from navsim_lite.geometry.polygons import pad_concatenate


def _padded_by_hand(arrays, fill):
    shape = np.max([a.shape for a in arrays], axis=0)
    out = np.full((sum(len(a) for a in arrays), *shape[1:]), fill, dtype=arrays[0].dtype)
    start = 0
    for a in arrays:
        out[(slice(start, start + len(a)), *map(slice, a.shape[1:]))] = a
        start += len(a)
    return out


@pytest.mark.parametrize("axis", [1, 2, 3])
def test_pad_concatenate_pads_the_varying_axis(axis):
    rng = np.random.default_rng(axis)
    for _ in range(20):
        arrays = []
        for _ in range(int(rng.integers(1, 6))):
            shape = [int(rng.integers(0, 3)), 3, 4, 2]
            shape[axis] = int(rng.integers(0, 5))
            arrays.append(rng.normal(size=shape))
        padded = pad_concatenate(arrays, np.inf)
        assert np.array_equal(padded, _padded_by_hand(arrays, np.inf))


def test_pad_concatenate_rejects_two_varying_axes():
    with pytest.raises(ValueError, match="one axis"):
        pad_concatenate([np.zeros((1, 2, 3)), np.zeros((1, 3, 2))], 0.0)
