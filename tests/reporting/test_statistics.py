"""Bootstrap intervals (seeded, reproducible), paired differences, spread over seeds; summary.json's
confidence_intervals."""

from __future__ import annotations

import json

import numpy as np
import pytest

from navsim_lite.evaluation.results import METRIC_COLUMNS, read_scores_csv, valid_values
from navsim_lite.evaluation.statistics import (
    BOOTSTRAP_RESAMPLES,
    bootstrap_interval,
    bootstrap_means,
    paired_difference,
    seed_spread,
    sign_flip_p_value,
)
from tests.reporting.helpers import NOISY, fake_run


def _scores(n: int, seed: int = 1) -> np.ndarray:
    return np.random.default_rng(seed).uniform(0.0, 1.0, n)


def test_interval_contains_the_mean_and_is_reproducible():
    values = _scores(300)
    low, high = bootstrap_interval(values)
    assert low < values.mean() < high
    assert bootstrap_interval(values) == (low, high)  # seeded: the same scores give the same interval
    assert len(bootstrap_means(values)) == BOOTSTRAP_RESAMPLES
    # about mean +- 1.96 standard errors for a large sample
    half_width = 1.96 * values.std(ddof=1) / np.sqrt(len(values))
    assert (high - low) / 2 == pytest.approx(half_width, rel=0.15)
    narrower = bootstrap_interval(_scores(3000))
    assert narrower[1] - narrower[0] < high - low


def test_degenerate_samples():
    assert bootstrap_interval([]) is None
    assert bootstrap_interval([0.25]) == (0.25, 0.25)
    assert bootstrap_interval([1.0] * 50) == (1.0, 1.0)


def test_large_samples_are_resampled_in_blocks():
    values = _scores(5000)
    means = bootstrap_means(values)  # 5000 x 2000 draws: more than one block
    assert means.shape == (BOOTSTRAP_RESAMPLES,) and np.all(np.isfinite(means))
    assert abs(means.mean() - values.mean()) < 0.01


def test_paired_difference_flags_a_real_difference_only():
    base = _scores(200)
    better = np.clip(base + 0.05 + 0.02 * np.random.default_rng(2).standard_normal(200), 0.0, 1.0)
    clear = paired_difference(better, base)
    assert clear.significant and clear.low > 0 and clear.num_tokens == 200
    same = paired_difference(base, base.copy())
    assert (same.mean, same.low, same.high, same.significant) == (0.0, 0.0, 0.0, False)
    noise = paired_difference(base, base[np.random.default_rng(3).permutation(200)])
    assert not noise.significant  # the same scores on shuffled tokens: no systematic difference
    assert clear.p_value < 0.01 and same.p_value == 1.0 and noise.p_value > 0.05
    with pytest.raises(ValueError):
        paired_difference([], [])


def test_sign_flip_p_value_matches_the_exact_permutation_test():
    """Five equal positive differences: of the 2^5 sign patterns, only all + and all - are as extreme, so
    the exact two-sided p-value is 2/32; the seeded Monte Carlo estimate is within its sampling error."""
    p = sign_flip_p_value([0.1] * 5)
    assert abs(p - 2 / 32) < 0.015
    assert p == sign_flip_p_value([0.1] * 5)  # fixed seed: the same p every time
    assert sign_flip_p_value([0.0, 0.0]) == 1.0


def test_seed_spread():
    assert seed_spread([0.8]) == (0.8, None)
    mean, std = seed_spread([0.7, 0.8, 0.9])
    assert mean == pytest.approx(0.8) and std == pytest.approx(0.1)


def test_summary_records_intervals_and_how_they_were_made(tmp_path):
    run = fake_run(tmp_path / "noisy", NOISY)
    summary = json.loads((run / "summary.json").read_text())
    intervals = summary["confidence_intervals"]
    assert {k: intervals[k] for k in ("level", "resamples", "seed")} == {
        "level": 0.95,
        "resamples": 2000,
        "seed": 0,
    }
    assert "percentile" in intervals["method"]
    rows = read_scores_csv(run / "scores.csv")
    assert set(intervals["metrics"]) == set(METRIC_COLUMNS)
    for name, column in METRIC_COLUMNS.items():
        low, high = intervals["metrics"][name]
        assert low <= summary["metrics"][name] <= high
        assert [low, high] == list(bootstrap_interval(valid_values(rows, column)))
    assert intervals["metrics"]["pdms"][0] < intervals["metrics"]["pdms"][1]  # noisy: scores vary
