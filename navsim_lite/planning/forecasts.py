"""Constant-velocity forecasts of the current frame's objects: all PDM-Closed knows about traffic
(pdm-score.md §4.1). Nothing of the scene's future is read."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from navsim_lite.geometry.boxes import convex_overlap, corners_of_boxes, ego_box
from navsim_lite.scene.scene import Scene
from navsim_lite.scene.tracks import TrackType
from navsim_lite.scoring.scoring_scene import MAP_RADIUS

# NAVSIM's object manager keeps the nearest objects of each kind.
MAX_OBJECTS = {"vehicle": 50, "pedestrian": 25, "bicycle": 10, "static": 50}
_KIND = {TrackType.VEHICLE: "vehicle", TrackType.PEDESTRIAN: "pedestrian", TrackType.BICYCLE: "bicycle"}


@dataclass(frozen=True, eq=False)
class ObjectFrames:
    """``N`` objects over ``F`` 0.1 s steps from the current frame (step 0): a forecast, or the logged
    future in the metric cache.

    ``boxes`` ``(F, N, 6)`` = x, y, heading, length, width, height (global); ``velocities`` ``(F, N, 2)``
    global; ``present`` ``(F, N)``; ``tokens`` and ``types`` ``(N,)``.
    """

    tokens: np.ndarray
    types: np.ndarray
    boxes: np.ndarray
    velocities: np.ndarray
    present: np.ndarray

    @property
    def is_static(self) -> np.ndarray:
        return ~np.isin(self.types, [int(t) for t in _KIND])


def _selected_objects(scene: Scene) -> np.ndarray:
    """Indices of the current frame's objects PDM-Closed keeps: within 100 m, not EGO, nearest per
    kind, and not touching the ego at t = 0 (NAVSIM's ``collided_track_ids``)."""
    i = scene.current_index
    tracks = scene.tracks
    ego = ego_box(scene.current_pose, scene.vehicle)
    valid = np.flatnonzero(tracks.valid[i] & (tracks.types != int(TrackType.EGO)))
    distance = np.hypot(tracks.x[i, valid] - ego[0], tracks.y[i, valid] - ego[1])
    near = distance <= MAP_RADIUS
    valid, distance = valid[near], distance[near]
    touching = convex_overlap(corners_of_boxes(ego), corners_of_boxes(tracks.boxes(i)[valid]))
    valid, distance = valid[~touching], distance[~touching]
    kinds = np.array([_KIND.get(TrackType(int(t)), "static") for t in tracks.types[valid]], dtype=object)
    keep = []
    for kind, limit in MAX_OBJECTS.items():
        mine = np.flatnonzero(kinds == kind)
        keep.extend(valid[mine[np.argsort(distance[mine], kind="stable")[:limit]]].tolist())
    return np.array(sorted(keep), dtype=np.int64)


def constant_velocity_forecast(
    scene: Scene, num_steps: int = 51, dt: float = 0.1, hold_steps: int = 2
) -> ObjectFrames:
    """Objects of the current frame moved at constant speed along their heading (static objects stay).

    A velocity pointing more than 90 degrees from the heading flips the heading. ``hold_steps`` keeps
    each forecast for that many 0.1 s steps, as NAVSIM builds its occupancy maps every 0.2 s.
    """
    i = scene.current_index
    tracks = scene.tracks
    idx = _selected_objects(scene)
    x, y, heading = tracks.x[i, idx], tracks.y[i, idx], tracks.heading[i, idx].copy()
    velocity = np.stack([tracks.vx[i, idx], tracks.vy[i, idx]], axis=-1)
    types = tracks.types[idx]
    static = ~np.isin(types, [int(t) for t in _KIND])
    speed = np.where(static, 0.0, np.linalg.norm(velocity, axis=-1))
    backwards = np.cos(np.arctan2(velocity[:, 1], velocity[:, 0]) - heading) < 0.0
    heading = np.where(backwards & (speed > 0), heading + np.pi, heading)
    times = (np.arange(num_steps) // hold_steps) * hold_steps * dt  # (F,)
    direction = np.stack([np.cos(heading), np.sin(heading)], axis=-1)
    centres = np.stack([x, y], axis=-1)[None] + times[:, None, None] * (speed[:, None] * direction)[None]
    dims = np.stack([tracks.length[i, idx], tracks.width[i, idx], tracks.height[i, idx]], axis=-1)
    boxes = np.concatenate(
        [
            centres,
            np.broadcast_to(heading[None, :, None], (num_steps, len(idx), 1)),
            np.broadcast_to(dims, (num_steps, *dims.shape)),
        ],
        axis=-1,
    )
    velocities = np.broadcast_to((speed[:, None] * direction)[None], (num_steps, len(idx), 2)).copy()
    return ObjectFrames(
        tokens=tracks.tokens[idx].copy(),
        types=types.copy(),
        boxes=np.ascontiguousarray(boxes),
        velocities=velocities,
        present=np.ones((num_steps, len(idx)), dtype=bool),
    )


RED_LIGHT_DEPTH = 0.5  # m: a red connector blocks from its entry; the IDM only needs the distance to it


def red_light_stops(scene: Scene, route_lane_ids: tuple[str, ...]) -> np.ndarray:
    """Boxes ``(M, 5)`` (x, y, heading, length, width) at the entry of every on-route lane connector whose
    signal is RED at the current frame: PDM-Closed treats them as static obstacles (pdm-score.md §4.1).
    Connectors the ego already stands in are skipped."""
    from navsim_lite.geometry.polylines import polyline_headings
    from navsim_lite.scene.ego import TrafficLightStatus
    from navsim_lite.scene.map import MapLayer

    i = scene.current_index
    lights = scene.traffic_lights
    ego = corners_of_boxes(ego_box(scene.current_pose, scene.vehicle))
    boxes = []
    for lane_id in route_lane_ids:
        lane = scene.map.lanes[lane_id]
        if lane.layer != MapLayer.LANE_CONNECTOR or lane.traffic_light_id is None:
            continue
        if lights.status(i, lane.traffic_light_id) != TrafficLightStatus.RED:
            continue
        heading = polyline_headings(lane.centerline)[0]
        width = (
            2.0 * float(np.linalg.norm(lane.left_boundary[0] - lane.centerline[0]))
            if len(lane.left_boundary)
            else 3.0
        )
        entry = lane.centerline[0] + RED_LIGHT_DEPTH / 2 * np.array([np.cos(heading), np.sin(heading)])
        box = np.array([entry[0], entry[1], heading, RED_LIGHT_DEPTH, max(width, 1.0)])
        if not convex_overlap(ego, corners_of_boxes(box)):
            boxes.append(box)
    return np.array(boxes).reshape(-1, 5)


UNEXPLAINED_STOPS = "unexplained_stops"  # log metadata key written by the real-data importers


def recorded_stop_boxes(scene: Scene) -> np.ndarray:
    """Stop lines ``(M, 5)`` where the recorded human waits with nothing recorded ahead of it (a signal
    or stop sign the source does not record; `navsim_lite.scenes.importers.convert.unexplained_stops`),
    for the stops that have not ended by the current frame and begin within the window's future. The
    importer lists them in ``metadata.extra["unexplained_stops"]``; logs without the key (synthetic,
    OpenScene, parity) get none, so PDM-Closed plans there exactly as before."""
    stops = scene.metadata.extra.get(UNEXPLAINED_STOPS)
    if not stops:
        return np.zeros((0, 5))
    last_tick = scene.window_start + len(scene.timestamps_us) - 1
    ego = corners_of_boxes(ego_box(scene.current_pose, scene.vehicle))
    boxes = [
        np.asarray(stop["box"], dtype=np.float64)
        for stop in stops
        if stop["end_tick"] > scene.current_tick and stop["start_tick"] <= last_tick
    ]
    return np.array([b for b in boxes if not convex_overlap(ego, corners_of_boxes(b))]).reshape(-1, 5)
