"""EC: two-frame extended comfort (v2, weight 2, {0, 1}; pdm-score.md §3.9): the plan of this frame
against the plan of the frame 0.5 s earlier, over their 36 common samples. Shapes: states ``(R, T, 11)``."""

from __future__ import annotations

from collections.abc import Mapping
from typing import TYPE_CHECKING

import numpy as np

from navsim_lite.metrics.base import Explanation, MetricOutput, explained_rows
from navsim_lite.metrics.comfort import derivative, phase_unwrap, smoothed_acceleration
from navsim_lite.simulation.state import StateIndex

if TYPE_CHECKING:
    from navsim_lite.scoring.rows import ProposalRows

NAME = "extended_comfort"
MAX_RMS_ACCELERATION = 0.7  # m/s^2
MAX_RMS_JERK = 0.5  # m/s^3
MAX_RMS_YAW_RATE = 0.1  # rad/s
MAX_RMS_YAW_ACCELERATION = 0.1  # rad/s^2
MAX_FRAME_GAP_S = 0.55


def _features(states: np.ndarray, interval_s: float) -> list[np.ndarray]:
    ax = states[..., StateIndex.ACCELERATION_X]
    ay = states[..., StateIndex.ACCELERATION_Y]
    acceleration = smoothed_acceleration(np.hypot(ax, ay))
    headings = phase_unwrap(states[..., StateIndex.HEADING])
    return [
        acceleration,
        derivative(acceleration, interval_s, window_length=15),
        derivative(headings, interval_s, window_length=5, poly_order=2),
        derivative(headings, interval_s, window_length=5, poly_order=2, order=2),
    ]


def extended_comfort(
    current: np.ndarray, previous: np.ndarray | None, frame_gap_s: float = 0.5, interval_s: float = 0.1
) -> np.ndarray:
    """EC ``(P,)`` of current states ``(P, T, 11)`` against the previous frame's states ``(P, T, 11)`` (or
    one ``(T, 11)`` for all); NaN where there is no previous frame (its weight then drops out of EPDMS)."""
    if previous is None:
        return np.full(current.shape[0], np.nan)
    if not 0.0 < frame_gap_s < MAX_FRAME_GAP_S:
        return np.full(current.shape[0], np.nan)
    overlap = int(round(frame_gap_s / interval_s))
    previous = np.broadcast_to(previous, current.shape)
    now = _features(current[:, :-overlap], interval_s)
    before = _features(previous[:, overlap:], interval_s)
    limits = (MAX_RMS_ACCELERATION, MAX_RMS_JERK, MAX_RMS_YAW_RATE, MAX_RMS_YAW_ACCELERATION)
    ok = np.ones(current.shape[0], dtype=bool)
    for a, b, limit in zip(now, before, limits, strict=True):
        ok &= np.sqrt(np.mean((a - b) ** 2, axis=-1)) <= limit
    return np.where(ok, 1.0, 0.0)


def evaluate(rows: ProposalRows, terms: Mapping[str, MetricOutput]) -> MetricOutput:
    """EC ``(R,)`` against ``rows.previous_states``; NaN without them."""
    ec = extended_comfort(rows.states, rows.previous_states)
    explanations = [
        (p, Explanation(NAME, None, None, "inconsistent with the previous frame's plan"))
        for p in explained_rows(ec < 1.0, rows.explain)
    ]
    return MetricOutput(ec, explanations)
