"""LK: lane keeping (v2, weight 2, {0, 1}; pdm-score.md §3.8). Shapes: centreline distance ``(R, T)``."""

from __future__ import annotations

from collections.abc import Mapping
from typing import TYPE_CHECKING

import numpy as np

from navsim_lite.metrics.base import Explanation, MetricOutput, explained_rows, seconds

if TYPE_CHECKING:
    from navsim_lite.scoring.rows import ProposalRows

NAME = "lane_keeping"

MAX_LATERAL_DEVIATION_M = 0.5
MAX_DEVIATION_TIME_S = 2.0


def lane_keeping(
    centre_distance: np.ndarray, in_intersection: np.ndarray, interval_s: float = 0.1
) -> tuple[np.ndarray, np.ndarray]:
    """LK ``(P,)`` and the step where it fails ``(P,)`` (inf if it does not) from the distance of the ego
    centre to the route centreline ``(P, T)``. Steps inside an intersection are skipped without resetting
    the run of deviating steps; a run of ceil(2.0 / 0.1) = 20 deviating steps fails."""
    limit = int(np.ceil(MAX_DEVIATION_TIME_S / interval_s))
    run = np.zeros(centre_distance.shape[0], dtype=np.int64)
    failed_at = np.full(centre_distance.shape[0], np.inf)
    for step in range(centre_distance.shape[1]):
        deviating = centre_distance[:, step] > MAX_LATERAL_DEVIATION_M
        counted = ~in_intersection[:, step]
        run = np.where(counted, np.where(deviating, run + 1, 0), run)
        newly = (run >= limit) & np.isinf(failed_at)
        failed_at[newly] = step
    return np.where(np.isinf(failed_at), 1.0, 0.0), failed_at


def evaluate(rows: ProposalRows, terms: Mapping[str, MetricOutput]) -> MetricOutput:
    distance = rows.pack.centerlines.distance(rows.centres, rows.row_scene)
    lk, lk_step = lane_keeping(distance, rows.centre_in_intersection, rows.interval_s)
    explanations = []
    for p in explained_rows(lk < 1.0, rows.explain):
        step = int(lk_step[p])
        at = seconds(step, rows.interval_s)
        explanations.append(
            (p, Explanation(NAME, step, at, f"more than 0.5 m off the centreline for 2 s by {at} s"))
        )
    return MetricOutput(lk, explanations)
