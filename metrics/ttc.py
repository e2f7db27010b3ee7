"""TTC: time to collision within bound (weighted 5, {0, 1}; pdm-score.md §3.6).

The ego box at step i is moved straight ahead at its current speed by 0, 0.3, 0.6 and 0.9 s and tested
against the logged boxes at step i + delta. Events are visited in (step, delta) order; a non-violating
event puts the object on the proposal's skip list, and events while the ego is slower than 0.005 m/s are
skipped without listing. So TTC fails exactly when some object's first counted event is a violation.

Shapes: events ``(R, T', D, N)`` (R proposals, T' ego steps, D projections, N objects of the row's scene);
first events ``(E,)``, one per (proposal, object) that has one.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import TYPE_CHECKING

import numpy as np
from numba import vectorize

from navsim_lite.errors import InputError
from navsim_lite.geometry.se2 import relative_angle
from navsim_lite.metrics.base import Explanation, MetricOutput, explained_rows, minimum_by_row, seconds

if TYPE_CHECKING:
    from navsim_lite.scoring.rows import ProposalRows

NAME = "time_to_collision_within_bound"
V2_LAST_STEP = 31  # v2 caches 41 frames, so TTC checks ego steps 0..31 only
PROJECTION_STEPS = (0, 3, 6, 9)  # np.arange(0, 10, 3), in 0.1 s steps
STOPPED_SPEED = 5e-3  # m/s
AHEAD_ANGLE = np.deg2rad(30)
BEHIND_ANGLE = np.deg2rad(150)


def projection_velocity(poses: np.ndarray, speeds: np.ndarray) -> np.ndarray:
    """``(P, T, 2)`` straight-ahead velocity (cos, sin of the heading of ``poses (P, T, >=3)`` times speed)."""
    velocity = np.empty((*speeds.shape, 2))
    np.multiply(np.cos(poses[..., 2]), speeds, out=velocity[..., 0])
    np.multiply(np.sin(poses[..., 2]), speeds, out=velocity[..., 1])
    return velocity


_PROJECTION_FRAMES = np.array(PROJECTION_STEPS)  # the frames (0.1 s) each projection reads ahead


def projection_offsets(interval_s: float = 0.1) -> np.ndarray:
    """``(D,)`` projection times in seconds: 0, 0.3, 0.6, 0.9."""
    return np.array([float(step) * interval_s for step in PROJECTION_STEPS])


@vectorize(["boolean(float64, boolean)"], cache=True)
def is_violation(relative_angle, ego_in_risky_area):
    """An event violates when the object is ahead (< 30 deg), or the ego straddles lanes, is off-road or has
    its rear axle in an intersection and the object is not behind (> 150 deg). NaN angles are neither. A
    ufunc."""
    return relative_angle < AHEAD_ANGLE or (ego_in_risky_area and not relative_angle > BEHIND_ANGLE)


def time_to_collision_within_bound(
    num_proposals: int, proposal: np.ndarray, step: np.ndarray, violates: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """TTC ``(P,)`` and the ego step of the first violation ``(P,)`` (inf if none), from the first events
    ``(E,)`` of each (proposal, object): its ``proposal``, ego ``step`` and whether it ``violates``."""
    proposal, step = proposal[violates], step[violates].astype(np.float64)
    steps = minimum_by_row(num_proposals, proposal, step, np.inf)
    return np.where(np.isfinite(steps), 0.0, 1.0), steps


def evaluate(rows: ProposalRows, terms: Mapping[str, MetricOutput]) -> MetricOutput:
    """TTC ``(R,)``; details: the time of the first violation ``(R,)`` (inf where none)."""
    states, pack, row_scene = rows.states, rows.pack, rows.row_scene
    last_step = rows.num_steps - 1 if rows.version == "v1" else min(rows.num_steps - 1, V2_LAST_STEP)
    offsets = _PROJECTION_FRAMES
    if pack.num_frames < last_step + 1 + offsets[-1]:
        raise InputError(f"{pack.num_frames} observation frames, TTC needs {last_step + 1 + offsets[-1]}")
    speeds = rows.speeds[:, : last_step + 1]
    velocity = projection_velocity(states[:, : last_step + 1], speeds)  # (R, T', 2)
    d = len(offsets)
    moving = speeds >= STOPPED_SPEED  # slower events are skipped without listing
    first_flat = rows.first_contacts(
        last_step + 1, velocity, projection_offsets(rows.interval_s), offsets, moving
    )
    p_idx, n_idx = np.nonzero(first_flat >= 0)
    if not len(p_idx):  # no event at all: nothing violates
        nothing = np.full(rows.num_rows, np.inf)
        return MetricOutput(np.ones(rows.num_rows), [], {"time_to_ttc_infraction_s": nothing})
    t_idx = first_flat[p_idx, n_idx] // d
    frame = t_idx + offsets[first_flat[p_idx, n_idx] % d]
    angle = relative_angle(
        states[p_idx, t_idx, :3], pack.objects.centroids_at(pack.object_index(row_scene[p_idx], n_idx), frame)
    )
    risky = rows.risky_area[p_idx, t_idx] | rows.rear_axle_in_intersection[p_idx, t_idx]
    violates = is_violation(angle, risky)
    ttc, ttc_step = time_to_collision_within_bound(rows.num_rows, p_idx, t_idx, violates)
    explanations = []
    for k in explained_rows(violates, rows.explain):  # in row order, as np.nonzero lists them
        p, n = int(p_idx[k]), int(n_idx[k])
        step, delta = divmod(int(first_flat[p, n]), d)
        token, type_name = rows.describe(p, n)
        at = seconds(step, rows.interval_s)
        explanations.append((p, Explanation(
            NAME, step, at, f"{type_name} {token} within {PROJECTION_STEPS[delta] / 10:.1f} s of the ego projected from {at} s",
            token=token, object_type=type_name,
        )))  # fmt: skip
    return MetricOutput(ttc, explanations, {"time_to_ttc_infraction_s": ttc_step * rows.interval_s})
