"""Batched IDM rollouts along paths: PDM-Closed's proposals (pdm-score.md §4.3)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numba import njit

from navsim_lite.geometry.boxes import corners_of_boxes, ego_box, quads_distance, quads_overlap
from navsim_lite.geometry.polylines import Path
from navsim_lite.planning.forecasts import ObjectFrames
from navsim_lite.scene.vehicle import PACIFICA, VehicleParameters


@dataclass(frozen=True)
class IDMParameters:
    min_gap: float = 1.0  # m
    headway: float = 1.5  # s
    accel_max: float = 1.5  # m/s^2
    decel_max: float = 3.0  # m/s^2
    exponent: float = 10.0  # NAVSIM's value, not the textbook 4


@dataclass(frozen=True, eq=False)
class Rollout:
    """``P`` proposals over ``T`` 0.1 s steps: ``poses`` ``(P, T, 3)`` on their path, ``progress`` and
    ``speed`` ``(P, T)``; ``path_index`` and ``target_speed`` ``(P,)``."""

    poses: np.ndarray
    progress: np.ndarray
    speed: np.ndarray
    path_index: np.ndarray
    target_speed: np.ndarray


def idm_acceleration(
    speed: np.ndarray,
    gap: np.ndarray,
    lead_speed: np.ndarray,
    target_speed: np.ndarray,
    params: IDMParameters,
) -> np.ndarray:
    """IDM acceleration ``(P,)``, clipped to [-decel_max, accel_max]; ``gap`` already clamped to min_gap."""
    desired_gap = (
        params.min_gap
        + speed * params.headway
        + speed * (speed - lead_speed) / (2.0 * np.sqrt(params.accel_max * params.decel_max))
    )
    free_road = (speed / target_speed) ** params.exponent
    accel = params.accel_max * (1.0 - free_road - (desired_gap / gap) ** 2)
    return np.clip(accel, -params.decel_max, params.accel_max)


class Corridor:
    """A path substring buffered by half the ego width with square caps, as 1 m rectangles."""

    def __init__(self, path: Path, start: float, length: float, width: float):
        end = min(start + length, path.length)
        count = max(int(np.ceil(end - start)), 1)
        s = np.linspace(start, max(end, start + 1e-3), count + 1)
        s[0] -= width / 2.0
        s[-1] += width / 2.0
        points = path.interpolate(s)
        mid = (points[1:, :2] + points[:-1, :2]) / 2.0
        delta = points[1:, :2] - points[:-1, :2]
        seg_len = np.maximum(np.linalg.norm(delta, axis=1), 1e-3)
        heading = np.arctan2(delta[:, 1], delta[:, 0])
        boxes = np.column_stack([mid, heading, seg_len + 0.05, np.full(len(mid), width)])
        self.corners = corners_of_boxes(boxes)  # (K, 4, 2)
        self.centres = mid
        # Every corridor point lies within this radius of some rectangle centre.
        self.reach = float(np.hypot(seg_len.max() + 0.05, width) / 2.0)

    def intersects(self, object_corners: np.ndarray) -> np.ndarray:
        """``(N,)`` bool for object corners ``(N, 4, 2)``."""
        return _corridor_hits(self.corners, self.centres, self.reach, np.ascontiguousarray(object_corners))


@njit(cache=True)
def _corridor_hits(rectangle_corners, rectangle_centres, reach: float, object_corners) -> np.ndarray:
    """Whether each object ``(N, 4, 2)`` touches one of the rectangles: a distance pre-filter (object centre
    within its corner radius plus ``reach`` of a rectangle centre) keeps the exact separating-axis test to
    the rectangles near it. Sums and roots are rounded as numpy's ``mean`` and ``norm`` round them."""
    hits = np.zeros(len(object_corners), dtype=np.bool_)
    for n in range(len(object_corners)):
        box = object_corners[n]
        cx = (((box[0, 0] + box[1, 0]) + box[2, 0]) + box[3, 0]) / 4.0
        cy = (((box[0, 1] + box[1, 1]) + box[2, 1]) + box[3, 1]) / 4.0
        radius = 0.0
        for v in range(4):
            dx, dy = box[v, 0] - cx, box[v, 1] - cy
            radius = max(radius, np.sqrt(dx * dx + dy * dy))
        for k in range(len(rectangle_centres)):
            dx, dy = cx - rectangle_centres[k, 0], cy - rectangle_centres[k, 1]
            if np.sqrt(dx * dx + dy * dy) <= radius + reach and quads_overlap(rectangle_corners[k], box):
                hits[n] = True
                break
    return hits


def _leading_agents(
    paths: list[Path],
    corridors: list[Corridor],
    path_index: np.ndarray,
    progress: np.ndarray,
    ego_corners: np.ndarray,
    object_boxes: np.ndarray,
    object_speed: np.ndarray,
    vehicle: VehicleParameters,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Lead (position along the path, speed, rear length) per proposal ``(P,)``: the nearest object in the
    path's corridor ahead of the ego, else a stop at the path's end."""
    lead_s = np.array([paths[p].length for p in path_index])
    lead_v = np.zeros(len(path_index))
    lead_rear = np.full(len(path_index), vehicle.length / 2.0)
    if len(object_boxes) == 0:
        return lead_s, lead_v, lead_rear
    obj_corners = corners_of_boxes(object_boxes[:, :5])
    for p, (path, corridor) in enumerate(zip(paths, corridors, strict=True)):
        inside = np.flatnonzero(corridor.intersects(obj_corners))
        if len(inside) == 0:
            continue
        rows = np.flatnonzero(path_index == p)
        along = path.project(object_boxes[inside, :2])
        relative_heading = object_boxes[inside, 2] - path.interpolate(along)[:, 2]
        dist = quads_distance(ego_corners[rows], obj_corners[inside])  # (R, M)
        dist = np.where(along[None] > progress[rows][:, None], dist, np.inf)
        nearest = dist.argmin(axis=1)
        found = np.isfinite(dist[np.arange(len(rows)), nearest])
        rows, nearest = rows[found], nearest[found]
        lead_s[rows] = progress[rows] + dist[found, nearest]
        lead_v[rows] = object_speed[inside[nearest]] * np.cos(relative_heading[nearest])
        lead_rear[rows] = 0.0
    return lead_s, lead_v, lead_rear


def rollout_proposals(
    paths: list[Path],
    target_speeds: np.ndarray,
    ego_pose: np.ndarray,
    ego_speed: float,
    forecast: ObjectFrames,
    num_steps: int = 50,
    dt: float = 0.1,
    phantom_first_leader: bool = True,
    params: IDMParameters | None = None,
    vehicle: VehicleParameters = PACIFICA,
    lead_update_every: int = 2,
    stop_boxes: np.ndarray | None = None,
) -> Rollout:
    """IDM along each path at each target speed, path-major (path 0 with every speed, then path 1 ...).

    Each proposal starts at the ego rear axle projected onto its path with the ego's speed. Leading
    agents are refreshed every ``lead_update_every`` steps; with ``phantom_first_leader`` (NAVSIM
    v1.1) the first step sees the zero-initialised leader at arc length 0, as the official code does.
    ``stop_boxes`` ``(M, 5)`` are extra static obstacles for the leader search only (red lights).
    """
    params = params or IDMParameters()
    target_speeds = np.asarray(target_speeds, dtype=np.float64)
    path_index = np.repeat(np.arange(len(paths)), len(target_speeds))
    target = np.tile(target_speeds, len(paths))
    num = len(path_index)
    start = np.array(
        [paths[p].project(np.asarray(ego_pose)[:2]) for p in range(len(paths))], dtype=np.float64
    )
    corridor_length = float(target_speeds.max()) * num_steps * dt
    corridors = [
        Corridor(path, s0, corridor_length, vehicle.width) for path, s0 in zip(paths, start, strict=True)
    ]
    progress = np.zeros((num, num_steps + 1))
    speed = np.zeros((num, num_steps + 1))
    progress[:, 0] = start[path_index]
    speed[:, 0] = ego_speed
    stops = (
        np.zeros((0, 5)) if stop_boxes is None else np.asarray(stop_boxes, dtype=np.float64).reshape(-1, 5)
    )
    object_speed = np.concatenate(
        [
            np.where(forecast.is_static, 0.0, np.linalg.norm(forecast.velocities[0], axis=-1)),
            np.zeros(len(stops)),
        ]
    )
    lead_s, lead_v, lead_rear = np.zeros(num), np.zeros(num), np.zeros(num)
    for step in range(1, num_steps + 1):
        refresh = step % lead_update_every == 0 or (step == 1 and not phantom_first_leader)
        if refresh:
            poses = _poses(paths, path_index, progress[:, step - 1])
            ego_corners = corners_of_boxes(ego_box(poses, vehicle))
            obs_step = min(step, forecast.boxes.shape[0] - 1)
            lead_s, lead_v, lead_rear = _leading_agents(
                paths,
                corridors,
                path_index,
                progress[:, step - 1],
                ego_corners,
                np.concatenate([forecast.boxes[obs_step, :, :5], stops]),
                object_speed,
                vehicle,
            )
        gap = np.maximum(lead_s - progress[:, step - 1] - lead_rear, params.min_gap)
        accel = idm_acceleration(speed[:, step - 1], gap, lead_v, target, params)
        progress[:, step] = progress[:, step - 1] + speed[:, step - 1] * dt
        speed[:, step] = speed[:, step - 1] + accel * dt
    return Rollout(_poses(paths, path_index, progress), progress, speed, path_index, target)


def _poses(paths: list[Path], path_index: np.ndarray, progress: np.ndarray) -> np.ndarray:
    """Poses ``(P, ..., 3)`` at arc lengths ``progress (P, ...)`` along each proposal's path."""
    out = np.empty((*progress.shape, 3))
    for p, path in enumerate(paths):
        rows = path_index == p
        out[rows] = path.interpolate(progress[rows])
    return out
