"""DDC: driving direction compliance ({0, 0.5, 1}; pdm-score.md §3.3). Weight 0 in v1.1, a multiplier in v2.

Shapes: ego centres ``(R, T, 2)``, ego-area flags ``(R, T, 3)``, window sums ``(R, T)``."""

from __future__ import annotations

from collections.abc import Mapping
from typing import TYPE_CHECKING

import numpy as np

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
    progress = np.zeros(centres.shape[:2], dtype=np.float64)
    progress[:, 1:] = np.linalg.norm(centres[:, 1:] - centres[:, :-1], axis=-1)
    mask = ego_areas[..., ONCOMING_TRAFFIC]
    if in_intersection is not None:
        mask = mask & ~in_intersection
    progress[~mask] = 0.0
    horizon = int(HORIZON_S / interval_s)
    windows = np.zeros_like(progress)
    rows = np.flatnonzero(mask.any(axis=1))  # the others' windows sum zeros only
    if len(rows):
        moved = progress[rows]
        windows[rows] = np.stack(
            [moved[:, max(0, t - horizon) : t + 1].sum(axis=-1) for t in range(moved.shape[1])], axis=-1
        )
    return windows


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
