"""The rare jaywalker: a pedestrian crossing the road ahead of the ego away from any crosswalk.

SUMO's pedestrians only cross at crossings, so the jaywalker is added after the simulation: it walks
straight across the ego's future path and clears it a few seconds before the ego gets there. SUMO's
traffic cannot see it, so it is only added when it keeps clear of every box, the ego's included.
"""

from __future__ import annotations

import numpy as np

from navsim_lite.geometry.boxes import convex_overlap
from navsim_lite.scene import EgoStates, Map, MapLayer, Tracks, TrackType, VehicleParameters
from navsim_lite.scenes.synthetic.invariants import (
    corners_of_boxes,
    ego_corners,
    inside_any,
)

PROBABILITY = 0.15
WALK_SPEED = (1.1, 1.7)  # m/s
CLEARS_EGO_PATH_S = (2.5, 5.0)  # how long before the ego reaches the crossing point it is across
HALF_CROSSING_M = 12.0  # starts and ends this far either side of the ego's path
CLEARANCE_M = 1.0  # kept from every box
SIZE = (0.5, 0.6, 1.75)  # length, width, height
FIRST_CROSS_TICK = 60
LAST_CROSS_MARGIN = 10


def maybe_add_jaywalker(
    rng: np.random.Generator, tracks: Tracks, ego: EgoStates, vehicle: VehicleParameters, map_: Map
) -> Tracks:
    """``tracks`` with a jaywalker added, with probability `PROBABILITY` and where one fits safely."""
    num_ticks = len(ego)
    # the ego must reach the crossing point after 6 s and at least 1 s before the log ends
    if rng.random() >= PROBABILITY or num_ticks <= FIRST_CROSS_TICK + LAST_CROSS_MARGIN:
        return tracks
    cross_tick = int(rng.integers(FIRST_CROSS_TICK, num_ticks - LAST_CROSS_MARGIN))
    speed = float(rng.uniform(*WALK_SPEED))
    clear = float(rng.uniform(*CLEARS_EGO_PATH_S))
    point = np.array([ego.x[cross_tick], ego.y[cross_tick]])
    if ego.vx[cross_tick] < 2.0 or not _on_plain_road(point, map_):
        return tracks
    side = float(rng.choice([-1.0, 1.0]))
    heading = ego.heading[cross_tick] + side * np.pi / 2
    direction = np.array([np.cos(heading), np.sin(heading)])
    # at `cross_tick` the walker is `clear * speed` past the ego's path (and more than the ego's width)
    passed = max(clear * speed, vehicle.half_width + 2 * CLEARANCE_M)
    t = np.arange(num_ticks) * 0.1
    along = passed + (t - t[cross_tick]) * speed
    walking = np.abs(along) <= HALF_CROSSING_M
    xy = point + along[:, None] * direction
    boxes = np.zeros((num_ticks, 5))
    boxes[:, :2], boxes[:, 2] = xy, heading
    boxes[:, 3], boxes[:, 4] = SIZE[0] + 2 * CLEARANCE_M, SIZE[1] + 2 * CLEARANCE_M
    padded = corners_of_boxes(boxes)[walking]
    ego_box = ego_corners(ego.x, ego.y, ego.heading, vehicle)[walking]
    if convex_overlap(padded, ego_box).any():
        return tracks
    others = np.stack([tracks.x, tracks.y, tracks.heading, tracks.length, tracks.width], axis=-1)[walking]
    if (convex_overlap(padded[:, None], corners_of_boxes(others)) & tracks.valid[walking]).any():
        return tracks
    column = {
        "x": xy[:, 0], "y": xy[:, 1], "heading": np.full(num_ticks, heading),
        "vx": np.full(num_ticks, speed * direction[0]), "vy": np.full(num_ticks, speed * direction[1]),
        "length": np.full(num_ticks, SIZE[0]), "width": np.full(num_ticks, SIZE[1]), "height": np.full(num_ticks, SIZE[2]),
    }  # fmt: skip
    return Tracks(
        tokens=np.append(tracks.tokens, "jaywalker"),
        types=np.append(tracks.types, np.int8(TrackType.PEDESTRIAN)),
        valid=np.concatenate([tracks.valid, walking[:, None]], axis=1),
        **{
            name: np.concatenate([getattr(tracks, name), np.where(walking, v, 0.0)[:, None]], axis=1)
            for name, v in column.items()
        },
    )


def _on_plain_road(point: np.ndarray, map_: Map) -> bool:
    """On a roadblock, outside intersections and crosswalks (that would not be jaywalking)."""
    layers = (MapLayer.ROADBLOCK, MapLayer.INTERSECTION, MapLayer.CROSSWALK)
    on = {layer: inside_any(point[None], [p for _, p in map_.polygons_of(layer)])[0] for layer in layers}
    return bool(on[MapLayer.ROADBLOCK] and not on[MapLayer.INTERSECTION] and not on[MapLayer.CROSSWALK])
