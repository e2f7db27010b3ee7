"""Per-token measures of a plan beside NAVSIM's scores: its displacement from the human future (L2) and,
for multi-modal agents, how the driven mode compares with the others.

Column names here are the scores.csv columns; `navsim_lite.evaluation.results` averages them.
"""

from __future__ import annotations

import math
from collections.abc import Mapping

import numpy as np

L2_HORIZONS_S = (1.0, 2.0, 3.0, 4.0)


def l2_column(horizon_s: float) -> str:
    return f"l2_{horizon_s:g}s"


L2_COLUMNS = tuple(l2_column(h) for h in L2_HORIZONS_S)

# per-token columns of a multi-modal agent (absent for single-mode agents)
NUM_MODES = "num_modes"
ORACLE_SCORE = "oracle_score"  # best PDMS over the K modes
MEAN_MODE_SCORE = "mean_mode_score"
DRIVEN_IS_BEST = "driven_is_best"  # the driven plan scores at least as high as every mode (ties count)
MODE_DIVERSITY_M = "mode_diversity_m"  # mean pairwise distance between the modes' final positions
MODE_COLUMNS = (NUM_MODES, ORACLE_SCORE, MEAN_MODE_SCORE, DRIVEN_IS_BEST, MODE_DIVERSITY_M)


def positions_at(poses: np.ndarray, interval_s: float, times_s: np.ndarray) -> np.ndarray:
    """Positions ``(T, 2)`` of a plan ``poses (N, 3)`` (at ``interval_s, 2 interval_s, ...``, starting from
    the ego origin at 0 s) at ``times_s (T,)``, linearly interpolated in time; NaN past the plan's end."""
    times = interval_s * np.arange(len(poses) + 1)
    points = np.vstack([np.zeros(2), np.asarray(poses, dtype=np.float64)[:, :2]])
    inside = np.asarray(times_s) <= times[-1] + 1e-9
    out = np.full((len(times_s), 2), np.nan)
    for axis in range(2):
        out[inside, axis] = np.interp(np.asarray(times_s)[inside], times, points[:, axis])
    return out


def displacement_errors(
    poses: np.ndarray,
    interval_s: float,
    human_poses: np.ndarray,
    human_interval_s: float = 0.5,
    horizons_s: tuple[float, ...] = L2_HORIZONS_S,
) -> dict[str, float | None]:
    """L2 (m) between the plan's and the human's positions at each horizon: the distance at that time, not
    ST-P3's average over 0..t. ``poses (N, 3)`` and ``human_poses (M, 3)`` are in the current ego frame; a
    horizon past either's last pose is None."""
    times = np.asarray(horizons_s, dtype=np.float64)
    gaps = np.linalg.norm(
        positions_at(poses, interval_s, times) - positions_at(human_poses, human_interval_s, times), axis=-1
    )
    return {
        l2_column(h): (None if math.isnan(g) else float(g)) for h, g in zip(horizons_s, gaps, strict=True)
    }


def endpoint_diversity(modes: np.ndarray) -> float:
    """Mean distance (m) between the final positions of every pair of ``modes (K, N, 3)``; 0 for K = 1."""
    ends = np.asarray(modes, dtype=np.float64)[:, -1, :2]
    if len(ends) < 2:
        return 0.0
    first, second = np.triu_indices(len(ends), k=1)
    return float(np.linalg.norm(ends[first] - ends[second], axis=-1).mean())


def mode_columns(driven_score: float, mode_scores: np.ndarray, modes: np.ndarray) -> dict[str, object]:
    """The per-token mode columns from the driven plan's PDMS, each mode's PDMS ``(K,)`` and the modes
    ``(K, N, 3)``."""
    mode_scores = np.asarray(mode_scores, dtype=np.float64)
    oracle = float(mode_scores.max())
    return {
        NUM_MODES: len(mode_scores),
        ORACLE_SCORE: oracle,
        MEAN_MODE_SCORE: math.fsum(mode_scores) / len(mode_scores),
        DRIVEN_IS_BEST: bool(driven_score >= oracle),
        MODE_DIVERSITY_M: endpoint_diversity(modes),
    }


def has_modes(row: Mapping[str, object]) -> bool:
    return row.get(NUM_MODES) is not None


__all__ = [
    "L2_COLUMNS",
    "L2_HORIZONS_S",
    "MODE_COLUMNS",
    "displacement_errors",
    "endpoint_diversity",
    "has_modes",
    "l2_column",
    "mode_columns",
    "positions_at",
]
