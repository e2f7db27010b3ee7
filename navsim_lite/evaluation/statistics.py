"""How sure a mean over tokens is: percentile-bootstrap intervals, paired differences, spread over seeds.

The bootstrap resamples tokens with replacement ``BOOTSTRAP_RESAMPLES`` times from a generator seeded with
``BOOTSTRAP_SEED`` and takes the 2.5 and 97.5 percentiles of the resampled means (the percentile method,
numpy's linear interpolation between order statistics). The seed is fixed so that the same scores always
give the same interval; it does not depend on the run seed. A paired difference also gets the p-value of
a sign-flip permutation test (`sign_flip_p_value`), from a generator seeded the same way. Numpy only, no
torch.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

BOOTSTRAP_RESAMPLES = 2000
BOOTSTRAP_SEED = 0
CONFIDENCE_LEVEL = 0.95
BOOTSTRAP_METHOD = "percentile bootstrap over tokens"
_DRAWS_PER_BLOCK = 1 << 20  # resampled indices held at once, so 4,000+ tokens x 2,000 resamples stay small


def bootstrap_means(
    values: Sequence[float] | np.ndarray, resamples: int = BOOTSTRAP_RESAMPLES, seed: int = BOOTSTRAP_SEED
) -> np.ndarray:
    """Means ``(resamples,)`` of ``values (n,)`` resampled with replacement (n >= 1)."""
    values = np.asarray(values, dtype=np.float64)
    n = len(values)
    rng = np.random.default_rng(seed)
    block = max(1, _DRAWS_PER_BLOCK // n)
    means = np.empty(resamples)
    for start in range(0, resamples, block):
        stop = min(start + block, resamples)
        means[start:stop] = values[rng.integers(0, n, size=(stop - start, n))].mean(axis=1)
    return means


def bootstrap_interval(
    values: Sequence[float] | np.ndarray,
    level: float = CONFIDENCE_LEVEL,
    resamples: int = BOOTSTRAP_RESAMPLES,
    seed: int = BOOTSTRAP_SEED,
) -> tuple[float, float] | None:
    """The ``level`` percentile-bootstrap interval ``(low, high)`` of the mean of ``values``; None when
    there are no values."""
    if len(values) == 0:
        return None
    tail = 100.0 * (1.0 - level) / 2.0
    low, high = np.percentile(bootstrap_means(values, resamples, seed), [tail, 100.0 - tail])
    return float(low), float(high)


def bootstrap_settings() -> dict[str, object]:
    """What summary.json and the report tables record beside their intervals."""
    return {
        "method": BOOTSTRAP_METHOD,
        "level": CONFIDENCE_LEVEL,
        "resamples": BOOTSTRAP_RESAMPLES,
        "seed": BOOTSTRAP_SEED,
    }


@dataclass(frozen=True)
class PairedDifference:
    """Mean per-token difference ``a - b`` over ``num_tokens`` tokens scored by both, with its bootstrap
    interval and its two-sided sign-flip p-value; significant when the interval excludes 0."""

    mean: float
    low: float
    high: float
    num_tokens: int
    p_value: float

    @property
    def significant(self) -> bool:
        return self.low > 0.0 or self.high < 0.0


def paired_difference(
    a: Sequence[float] | np.ndarray, b: Sequence[float] | np.ndarray, level: float = CONFIDENCE_LEVEL
) -> PairedDifference:
    """``a (n,)`` and ``b (n,)`` are two agents' scores on the same n tokens, in the same order."""
    differences = np.asarray(a, dtype=np.float64) - np.asarray(b, dtype=np.float64)
    if differences.ndim != 1 or len(differences) == 0:
        raise ValueError(
            f"paired_difference needs two equal-length non-empty vectors, got {len(a)}, {len(b)}"
        )
    low, high = bootstrap_interval(differences, level)
    mean = math.fsum(differences) / len(differences)
    return PairedDifference(mean, low, high, len(differences), sign_flip_p_value(differences))


def sign_flip_p_value(
    differences: Sequence[float] | np.ndarray,
    resamples: int = BOOTSTRAP_RESAMPLES,
    seed: int = BOOTSTRAP_SEED,
) -> float:
    """Two-sided p-value of "the mean paired difference is 0": under that hypothesis each token's
    difference is as likely to have either sign, so the observed ``|mean|`` is compared with the means of
    ``resamples`` random sign flips; ``(1 + #{|flipped mean| >= |mean|}) / (1 + resamples)``, never 0.
    Identical runs (every difference 0) give 1."""
    differences = np.asarray(differences, dtype=np.float64)
    n = len(differences)
    observed = abs(differences.mean())
    rng = np.random.default_rng(seed)
    block = max(1, _DRAWS_PER_BLOCK // n)
    extreme = 0
    for start in range(0, resamples, block):
        stop = min(start + block, resamples)
        signs = rng.integers(0, 2, size=(stop - start, n)) * 2 - 1
        # a tolerance, so that flips giving the observed mean up to rounding count as extreme
        extreme += int(np.count_nonzero(np.abs((signs * differences).mean(axis=1)) >= observed - 1e-12))
    return (1 + extreme) / (1 + resamples)


def seed_spread(values: Sequence[float]) -> tuple[float, float | None]:
    """Mean and sample standard deviation (ddof 1) of one metric over training seeds; the deviation is
    None for a single seed."""
    values = np.asarray(values, dtype=np.float64)
    std = float(values.std(ddof=1)) if len(values) > 1 else None
    return math.fsum(values) / len(values), std


__all__ = [
    "BOOTSTRAP_METHOD",
    "BOOTSTRAP_RESAMPLES",
    "BOOTSTRAP_SEED",
    "CONFIDENCE_LEVEL",
    "PairedDifference",
    "bootstrap_interval",
    "bootstrap_means",
    "bootstrap_settings",
    "paired_difference",
    "seed_spread",
    "sign_flip_p_value",
]
