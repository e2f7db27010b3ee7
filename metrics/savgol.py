"""Savitzky-Golay filters as matrices, computed by scipy once per machine.

``savgol_filter(x, ...)`` with mode "interp" is linear in x, so it is the matrix ``savgol_filter(I, ...)``,
and a batch of signals is filtered by one product. Importing scipy.signal takes about 1.5 s (its
array-API wrappers parse every docstring), which every process that scores would pay for a few 41 x 41
matrices: each operator is kept in the user cache (``$NAVSIM_LITE_CACHE/savgol``, keyed by the scipy and
numpy versions and the filter's parameters), so scipy.signal is imported only where an operator is not
there yet.
"""

from __future__ import annotations

import hashlib
import io
from functools import lru_cache
from importlib.metadata import version

import numpy as np

from navsim_lite.io.atomic import atomic_write
from navsim_lite.scenes.default import cache_dir

CACHE_FOLDER = "savgol"


def _computed(num_samples: int, window: int, poly_order: int, order: int, interval_s: float) -> np.ndarray:
    from scipy.signal import savgol_filter

    return savgol_filter(
        np.eye(num_samples),
        polyorder=poly_order,
        window_length=window,
        deriv=order,
        delta=interval_s,
        axis=-1,
    )


@lru_cache(maxsize=64)
def savgol_operator(
    num_samples: int, window: int, poly_order: int, order: int, interval_s: float
) -> np.ndarray:
    """``(T, T)`` matrix S with ``savgol_filter(x, ...) == x @ S`` for signals x of T = ``num_samples``
    (window capped at T; derivative ``order`` at sample spacing ``interval_s``), read-only. A cached copy
    that does not read back as a finite ``(T, T)`` float64 array is computed again and replaced."""
    window = min(window, num_samples)
    parameters = (num_samples, window, poly_order, order, float(interval_s).hex())
    key = repr((version("scipy"), np.__version__, parameters))
    path = cache_dir() / CACHE_FOLDER / f"{hashlib.blake2b(key.encode(), digest_size=8).hexdigest()}.npy"
    try:
        operator = np.load(path, allow_pickle=False)
        if (
            operator.dtype != np.float64
            or operator.shape != (num_samples,) * 2
            or not np.isfinite(operator).all()
        ):
            raise ValueError(f"{path}: not a finite ({num_samples}, {num_samples}) float64 array")
    except (OSError, ValueError):
        operator = _computed(num_samples, window, poly_order, order, interval_s)
        buffer = io.BytesIO()
        np.save(buffer, operator, allow_pickle=False)
        try:
            with atomic_write(path) as stream:
                stream.write(buffer.getvalue())
        except OSError:
            pass  # a read-only cache only costs the import next time
    operator.setflags(write=False)
    return operator
