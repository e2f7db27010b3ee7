"""DDC: driving direction compliance ({0, 0.5, 1}; pdm-score.md §3.3). Weight 0 in v1.1, a multiplier in v2.

Shapes: ego centres ``(R, T, 2)``, ego-area flags ``(R, T, 3)``, window sums ``(R, T)``."""

from __future__ import annotations

from collections.abc import Mapping
from typing import TYPE_CHECKING

import numpy as np
from numba import njit

from navsim_lite.metrics.base import Explanation, MetricOutput, explained_rows, seconds
from navsim_lite.metrics.ego_area import ONCOMING_TRAFFIC

if TYPE_CHECKING:
    from navsim_lite.scoring.rows import ProposalRows

NAME = "driving_direction_compliance"

HORIZON_S = 1.0
COMPLIANCE_THRESHOLD_M = 2.0
VIOLATION_THRESHOLD_M = 6.0


def oncoming_progress_windows(
    centres: np.ndarray,
    ego_areas: np.ndarray,
    interval_s: float = 0.1,
    in_intersection: np.ndarray | None = None,
) -> np.ndarray:
    """``(P, T)`` centre distance travelled while in oncoming traffic, summed over the current and the 10
    previous steps. ``centres (P, T, 2)``; v2 passes ``in_intersection (P, T)`` to zero those steps."""
    mask = ego_areas[..., ONCOMING_TRAFFIC]
    if in_intersection is not None:
        mask = mask & ~in_intersection
    return _windows(centres, mask, int(HORIZON_S / interval_s))


@njit(cache=True)
def _windows(centres: np.ndarray, mask: np.ndarray, horizon: int) -> np.ndarray:
    """The window sums in one pass: a step's progress is ``np.linalg.norm`` of the centre displacement
    (sqrt(dx*dx + dy*dy)), 0 at t = 0 and outside ``mask``; each window adds as ``np.sum`` does
    (`_numpy_sum`). A row never in oncoming traffic sums zeros only and is skipped."""
    num_rows, num_steps = mask.shape
    windows = np.zeros((num_rows, num_steps))
    progress = np.zeros(num_steps)
    for r in range(num_rows):
        if not mask[r].any():
            continue
        for t in range(1, num_steps):
            dx = centres[r, t, 0] - centres[r, t - 1, 0]
            dy = centres[r, t, 1] - centres[r, t - 1, 1]
            progress[t] = np.sqrt(dx * dx + dy * dy) if mask[r, t] else 0.0
        progress[0] = 0.0
        for t in range(num_steps):
            start = max(0, t - horizon)
            windows[r, t] = _numpy_sum(progress[start : t + 1])
    return windows


@njit(cache=True)
def _numpy_sum(values: np.ndarray) -> float:
    """``np.sum`` of a contiguous float64 vector, bit for bit: numpy's reduction starts from 0 and adds
    the values by its pairwise scheme (`_pairwise_sum`)."""
    return 0.0 + _pairwise_sum(values)


@njit(cache=True)
def _pairwise_sum(values: np.ndarray) -> float:
    """numpy's ``pairwise_sum``: under 8 values one running sum; up to 128, eight running partial sums
    combined as ((r0 + r1) + (r2 + r3)) + ((r4 + r5) + (r6 + r7)), then the rest one by one; above that,
    the two halves (the first a multiple of 8 long) summed apart and added."""
    num = len(values)
    if num < 8:
        total = 0.0
        for value in values:
            total += value
        return total
    if num > 128:
        half = num // 2
        half -= half % 8
        return _pairwise_sum(values[:half]) + _pairwise_sum(values[half:])
    partial = values[:8].copy()
    end = num - num % 8
    for i in range(8, end, 8):
        for j in range(8):
            partial[j] += values[i + j]
    total = ((partial[0] + partial[1]) + (partial[2] + partial[3])) + (
        (partial[4] + partial[5]) + (partial[6] + partial[7])
    )
    for i in range(end, num):
        total += values[i]
    return total


def driving_direction_compliance(windows: np.ndarray) -> np.ndarray:
    """``(P,)`` from the window sums ``(P, T)``: max < 2 m -> 1, < 6 m -> 0.5, else 0."""
    worst = windows.max(axis=-1)
    return np.where(worst < COMPLIANCE_THRESHOLD_M, 1.0, np.where(worst < VIOLATION_THRESHOLD_M, 0.5, 0.0))


def evaluate(rows: ProposalRows, terms: Mapping[str, MetricOutput]) -> MetricOutput:
    """DDC ``(R,)``; v2 leaves out the steps with the ego centre in an intersection."""
    in_intersection = rows.centre_in_intersection if rows.version == "v2" else None
    windows = oncoming_progress_windows(rows.centres, rows.ego_areas, rows.interval_s, in_intersection)
    ddc = driving_direction_compliance(windows)
    explanations = []
    for p in explained_rows(ddc < 1.0, rows.explain):
        step = int(np.argmax(windows[p]))
        at = seconds(step, rows.interval_s)
        explanations.append((p, Explanation(
            NAME, step, at, f"{windows[p, step]:.2f} m against traffic within 1 s up to {at} s",
        )))  # fmt: skip
    return MetricOutput(ddc, explanations)
