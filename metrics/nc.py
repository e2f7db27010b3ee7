"""NC: no at-fault collisions (multiplier, {0, 0.5, 1}; pdm-score.md §3.1).

NAVSIM walks the steps in order; per proposal, a contact that is not at fault puts the object on an ignore
list for the rest of the horizon, while an at-fault contact keeps it. So an object counts exactly when its
*first* contact is at fault, and the collision time is that first contact. This is what is computed here,
for all proposals and objects at once.

Shapes: contacts ``(R, T, N)`` (R proposals, T steps, N objects of the row's scene); per object ``(R, N)``;
first contacts ``(E,)``, one per (proposal, object) that has one (8,192 proposals in a nuScenes scene of
181 objects: 27,000 of 1.5 million pairs).
"""

from __future__ import annotations

from collections.abc import Mapping
from enum import IntEnum
from typing import TYPE_CHECKING

import numpy as np
from numba import vectorize

from navsim_lite.geometry.boxes import FRONT_LEFT, FRONT_RIGHT, polygon_centroid, segment_overlaps_convex
from navsim_lite.geometry.se2 import relative_angle
from navsim_lite.metrics.base import Explanation, MetricOutput, explained_rows, minimum_by_row, seconds

if TYPE_CHECKING:
    from navsim_lite.scoring.rows import ProposalRows

NAME = "no_at_fault_collisions"

STOPPED_EGO_SPEED = 5e-2  # m/s, ego speed at or below which a contact is STOPPED_EGO
STOPPED_TRACK_SPEED = 5e-2  # m/s, first-sighting speed at or below which an agent counts as stopped
BEHIND_ANGLE = np.deg2rad(150)
STATIC_OBJECT_SCORE = 0.5


class CollisionType(IntEnum):
    """nuPlan's ``CollisionType``, in the order the classification checks them."""

    STOPPED_EGO_COLLISION = 0
    STOPPED_TRACK_COLLISION = 1
    ACTIVE_REAR_COLLISION = 2
    ACTIVE_FRONT_COLLISION = 3
    ACTIVE_LATERAL_COLLISION = 4


_COLLISION_NAMES = tuple(kind.name for kind in sorted(CollisionType))  # by value: a lookup, not an enum call


# the kinds as plain ints, which compiled code takes as constants
_STOPPED_EGO, _STOPPED_TRACK, _REAR, _FRONT, _LATERAL = (int(kind) for kind in sorted(CollisionType))


def classify_collisions(
    ego_speed: np.ndarray,
    track_stopped: np.ndarray,
    relative_angle: np.ndarray,
    front_bumper_contact: np.ndarray,
) -> np.ndarray:
    """`CollisionType` per contact, all arrays of one shape ``(E,)``: ego speed, whether the object is
    stopped (static, or agent at <= 0.05 m/s at its first sighting), the angle of its centroid from the ego
    rear axle (NaN counts as not behind) and whether the ego front bumper segment touches it."""
    return _first_collision_check(ego_speed, track_stopped, relative_angle, front_bumper_contact)


@vectorize(["int64(float64, boolean, float64, boolean)"], cache=True)
def _first_collision_check(ego_speed, track_stopped, relative_angle, front_bumper_contact):
    """`classify_collisions` of one contact: the first check that holds, in nuPlan's order (a compiled
    ufunc: the masked assignments were ten numpy calls)."""
    if ego_speed <= STOPPED_EGO_SPEED:
        return _STOPPED_EGO
    if track_stopped:
        return _STOPPED_TRACK
    if relative_angle > BEHIND_ANGLE:
        return _REAR
    return _FRONT if front_bumper_contact else _LATERAL


@vectorize(["boolean(int64, boolean)"], cache=True)
def at_fault(collision_type, ego_in_multiple_lanes_or_off_road):
    """Front and stopped-track contacts are at fault, lateral ones only while straddling lanes or off-road
    (a ufunc)."""
    return collision_type in (_FRONT, _STOPPED_TRACK) or (
        collision_type == _LATERAL and ego_in_multiple_lanes_or_off_road
    )


def no_at_fault_collisions(
    num_proposals: int, proposal: np.ndarray, step: np.ndarray, at_fault: np.ndarray, is_agent: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """NC ``(P,)`` and the step of the first at-fault collision ``(P,)`` (inf if none), from the first
    contacts ``(E,)`` of each (proposal, object): its ``proposal`` and ``step``, whether it is ``at_fault``
    and whether the object ``is_agent`` (vehicle/pedestrian/bicycle/ego: 0) or a static object (0.5)."""
    proposal, step = proposal[at_fault], step[at_fault].astype(np.float64)
    penalty = np.where(is_agent[at_fault], 0.0, STATIC_OBJECT_SCORE)
    return minimum_by_row(num_proposals, proposal, penalty, 1.0), minimum_by_row(
        num_proposals, proposal, step, np.inf
    )


def evaluate(rows: ProposalRows, terms: Mapping[str, MetricOutput]) -> MetricOutput:
    """NC ``(R,)`` of the ego boxes against the logged boxes at the same step; details: the time of the
    first at-fault collision ``(R,)`` (inf where none)."""
    states, pack, row_scene = rows.states, rows.pack, rows.row_scene
    coords = rows.coords
    first_step = rows.first_contacts(rows.num_steps)
    p_idx, n_idx = np.nonzero(first_step >= 0)
    if not len(p_idx):  # no contact at all (most scenes): nothing counts
        nothing = np.full(rows.num_rows, np.inf)
        return MetricOutput(np.ones(rows.num_rows), [], {"time_to_at_fault_collision_s": nothing})
    t_idx = first_step[p_idx, n_idx]
    o_idx = pack.object_index(row_scene[p_idx], n_idx)
    corners = pack.objects.at(o_idx, t_idx)
    angle = relative_angle(states[p_idx, t_idx, :3], polygon_centroid(corners))
    front = segment_overlaps_convex(
        coords[p_idx, t_idx, FRONT_LEFT], coords[p_idx, t_idx, FRONT_RIGHT], corners
    )
    kinds = classify_collisions(rows.speeds[p_idx, t_idx], pack.stopped[o_idx], angle, front)
    counted = at_fault(kinds, rows.risky_area[p_idx, t_idx])
    nc, collision_step = no_at_fault_collisions(rows.num_rows, p_idx, t_idx, counted, pack.is_agent[o_idx])
    explanations = []
    for k in explained_rows(counted, rows.explain):  # in row order, as np.nonzero lists them
        p, n, step = int(p_idx[k]), int(n_idx[k]), int(t_idx[k])
        kind = _COLLISION_NAMES[kinds[k]]
        token, type_name = rows.describe(p, n)
        at = seconds(step, rows.interval_s)
        explanations.append((p, Explanation(
            NAME, step, at, f"at-fault {kind} with {type_name} {token} at {at} s",
            token=token, object_type=type_name, collision_type=kind,
        )))  # fmt: skip
    return MetricOutput(nc, explanations, {"time_to_at_fault_collision_s": collision_step * rows.interval_s})
