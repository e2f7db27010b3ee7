"""Helpers shared by the scoring tests."""

import numpy as np


def every_made(corners: np.ndarray, centres: np.ndarray, radius: np.ndarray, usable: np.ndarray) -> tuple:
    """A search's store (`LazyObjects.arrays`) with every object's rows made and every pair's corners
    computed, from object-major ``corners (O, F, 4, 2)``, ``centres (O, F, 2)``, ``radius`` and ``usable
    (O, F)``: a search reading it requests nothing."""
    count, frames = usable.shape
    return (
        np.ascontiguousarray(corners).reshape(-1, 4, 2),
        np.arange(1, usable.size + 1, dtype=np.int32).reshape(usable.shape),  # (o, f) at row o * F + f, + 1
        np.zeros(usable.size + 1, dtype=np.int64),
        np.arange(count, dtype=np.int32),
        np.array([count]),
        centres,
        radius,
        usable,
        # no boxes to make rows from (every row is made, so none is read): one empty scene
        np.array([[0, frames, 0, 6]]),  # address, F, N, C
        np.array([0, count]),
    )
