"""HC: history comfort (v2, weight 2, {0, 1}; pdm-score.md §3.7): the six comfort checks over the logged
past prepended to the simulated states, with v2's windows and centre-shifted accelerations. Shapes: states ``(R, T, 11)``, history ``(H, 11)``."""

from __future__ import annotations

from collections.abc import Mapping
from typing import TYPE_CHECKING

import numpy as np

from navsim_lite.metrics.base import Explanation, MetricOutput, explained_rows
from navsim_lite.metrics.comfort import comfort_checks
from navsim_lite.simulation.state import StateIndex

if TYPE_CHECKING:
    from navsim_lite.scoring.rows import ProposalRows

NAME = "history_comfort"
V2_ACCELERATION_WINDOW = 8
V2_JERK_WINDOW = 15


def shifted_accelerations(states: np.ndarray, displacement: float) -> tuple[np.ndarray, np.ndarray]:
    """nuPlan's ``get_acceleration_shifted`` as v2 applies it: the x component gains d*omega^2 + d*alpha,
    the y component is left unchanged. ``states (P, T, 11)`` -> two ``(P, T)``."""
    omega = states[..., StateIndex.ANGULAR_VELOCITY]
    alpha = states[..., StateIndex.ANGULAR_ACCELERATION]
    ax = states[..., StateIndex.ACCELERATION_X] + displacement * omega**2 + displacement * alpha
    return ax, states[..., StateIndex.ACCELERATION_Y]


def history_comfort(
    states: np.ndarray, history: np.ndarray | None, displacement: float, interval_s: float = 0.1
) -> tuple[np.ndarray, np.ndarray]:
    """HC ``(P,)`` and its six checks ``(P, 6)``. ``history (H, 11)``: logged past states at (assumed)
    uniform 0.1 s spacing before t0; without a history HC is 1, as in NAVSIM."""
    if history is None or len(history) == 0:
        return np.ones(states.shape[0]), np.ones((states.shape[0], 6), dtype=bool)
    past = np.broadcast_to(history[None], (states.shape[0], *history.shape))
    joined = np.concatenate([past, states], axis=1)
    lon, lat = shifted_accelerations(joined, displacement)
    checks = comfort_checks(
        joined,
        interval_s,
        lon_lat_window=V2_ACCELERATION_WINDOW,
        jerk_window=V2_JERK_WINDOW,
        lon_acceleration=lon,
        lat_acceleration=lat,
    )
    return np.where(checks.all(axis=-1), 1.0, 0.0), checks


def evaluate(rows: ProposalRows, terms: Mapping[str, MetricOutput]) -> MetricOutput:
    """HC ``(R,)``, each row with the logged past of its own scene."""
    hc = np.ones(rows.num_rows)
    for s, scene in enumerate(rows.pack.scenes):
        in_scene = np.flatnonzero(rows.row_scene == s)
        history = None if scene.human_history is None else scene.human_history.states
        hc[in_scene] = history_comfort(
            rows.states[in_scene], history, rows.vehicle.rear_axle_to_center, rows.interval_s
        )[0]
    explanations = [
        (p, Explanation(NAME, None, None, "uncomfortable with the logged past prepended"))
        for p in explained_rows(hc < 1.0, rows.explain)
    ]
    return MetricOutput(hc, explanations)
