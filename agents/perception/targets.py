"""Target builders the learned agents share (agents.md §3.4 and §8.1): the human trajectory, the boxes of
the nearest vehicles and a bird's-eye semantic map of the forward half of the LiDAR square.

Everything is read from the `Scene` at the current tick, in the current ego frame (rear axle, x forward,
y left). The BEV is rasterised with numpy by pixel centre: a pixel takes a class when its centre lies
inside the class's polygon or box (even-odd rule, so polygon holes stay out); small boxes also paint
the pixel holding their centre, so that a pedestrian narrower than a pixel is never lost.
"""

from __future__ import annotations

import weakref
from dataclasses import dataclass
from typing import ClassVar

import numpy as np

from navsim_lite.agent import TargetBuilder
from navsim_lite.geometry.boxes import box_corners
from navsim_lite.scene import DRIVABLE_LAYERS, Map, MapLayer, Scene, TrackType

NUM_AGENTS = 30
AGENT_EXTENT_M = 32.0  # vehicles whose centre lies in the +-32 m LiDAR square (edges included, as NAVSIM)

BEV_ROWS = 32  # x in [0, 32) m ahead, 1 m per row
BEV_COLUMNS = 64  # y in [-32, 32) m, 1 m per column, growing to the left
BEV_HALF_WIDTH_M = BEV_COLUMNS / 2.0
CENTRELINE_STEP_M = 0.25  # centrelines are sampled this finely, so they paint ~1 px wide lines

BACKGROUND, ROAD, WALKWAY, CENTRELINE, STATIC_OBJECT, VEHICLE, PEDESTRIAN = range(7)
BEV_CLASSES = ("background", "road", "walkway", "centreline", "static_object", "vehicle", "pedestrian")
ROAD_LAYERS = (MapLayer.LANE, MapLayer.LANE_CONNECTOR, *DRIVABLE_LAYERS)  # every drivable polygon
STATIC_TYPES = (TrackType.TRAFFIC_CONE, TrackType.BARRIER, TrackType.CZONE_SIGN, TrackType.GENERIC_OBJECT)
VEHICLE_TYPES = (TrackType.VEHICLE, TrackType.BICYCLE)
PEDESTRIAN_TYPES = (TrackType.PEDESTRIAN,)
BOX_CLASSES = ((STATIC_OBJECT, STATIC_TYPES), (VEHICLE, VEHICLE_TYPES), (PEDESTRIAN, PEDESTRIAN_TYPES))


class TrajectoryTarget(TargetBuilder):
    """``trajectory (N, 3) float32``: the human's future poses (x, y, heading) in the current ego frame."""

    def __init__(self, num_poses: int = 8, interval_s: float = 0.5):
        self.num_poses, self.interval_s = num_poses, interval_s

    @property
    def name(self) -> str:  # the cache key carries the sampling
        return f"trajectory_{self.num_poses}x{self.interval_s:g}s"

    def compute_targets(self, scene: Scene) -> dict[str, np.ndarray]:
        return {"trajectory": scene.future_trajectory(self.num_poses, self.interval_s).astype(np.float32)}


class AgentBoxTargets(TargetBuilder):
    """``agent_boxes (30, 5) float32`` (x, y, heading, length, width) of the 30 VEHICLE tracks nearest to
    the rear axle whose centre lies in the +-32 m square at the current tick, nearest first, zero-padded;
    ``agent_valid (30,) uint8`` marks the real rows."""

    name: ClassVar[str] = "agent_boxes"

    def compute_targets(self, scene: Scene) -> dict[str, np.ndarray]:
        boxes, indices = scene.boxes_in_ego_frame()
        vehicles = boxes[scene.tracks.types[indices] == TrackType.VEHICLE]
        inside = (np.abs(vehicles[:, 0]) <= AGENT_EXTENT_M) & (np.abs(vehicles[:, 1]) <= AGENT_EXTENT_M)
        vehicles = vehicles[inside]
        nearest = np.argsort(np.hypot(vehicles[:, 0], vehicles[:, 1]), kind="stable")[:NUM_AGENTS]
        agent_boxes = np.zeros((NUM_AGENTS, 5), dtype=np.float32)
        agent_boxes[: len(nearest)] = vehicles[nearest]
        agent_valid = np.zeros(NUM_AGENTS, dtype=np.uint8)
        agent_valid[: len(nearest)] = 1
        return {"agent_boxes": agent_boxes, "agent_valid": agent_valid}


class BevSemanticTarget(TargetBuilder):
    """``bev_semantic (32, 64) uint8``: one class per 1 m pixel of the forward half of the LiDAR square.
    Row i covers x in [i, i + 1), column j covers y in [-32 + j, -31 + j) (the column grows to the left).

    Classes in painting order, later ones over earlier ones (NAVSIM's): 0 background, 1 road (lanes, lane
    connectors and every drivable area), 2 walkway, 3 centreline (lanes and connectors), 4 static objects
    (cones, barriers, construction signs, generic objects), 5 vehicles and bicycles, 6 pedestrians."""

    name: ClassVar[str] = "bev_semantic"

    def compute_targets(self, scene: Scene) -> dict[str, np.ndarray]:
        pose = scene.current_pose
        shapes = _map_shapes(scene.map)
        bev = np.zeros((BEV_ROWS, BEV_COLUMNS), dtype=np.uint8)
        bev[shapes.road.paint(pose)] = ROAD
        bev[shapes.walkway.paint(pose)] = WALKWAY
        bev[shapes.centrelines.paint(pose)] = CENTRELINE
        boxes, indices = scene.boxes_in_ego_frame()
        types = scene.tracks.types[indices]
        for value, kinds in BOX_CLASSES:
            bev[_box_mask(boxes[np.isin(types, kinds)])] = value
        return {"bev_semantic": bev}


def shared_target_builders() -> list[TargetBuilder]:
    """The target builders every learned agent uses: trajectory, agent boxes, BEV semantic map."""
    return [TrajectoryTarget(), AgentBoxTargets(), BevSemanticTarget()]


# --- rasterisation ---------------------------------------------------------------------------------------
def _to_pixels(points: np.ndarray) -> np.ndarray:
    """Ego-frame metres ``(..., 2)`` -> (row, column) coordinates in which pixel centres are integers."""
    return np.stack([points[..., 0] - 0.5, points[..., 1] + BEV_HALF_WIDTH_M - 0.5], axis=-1)


def _to_ego(pose: np.ndarray, points: np.ndarray) -> np.ndarray:
    x0, y0, heading = (float(v) for v in pose)
    cos, sin = np.cos(heading), np.sin(heading)
    dx, dy = points[..., 0] - x0, points[..., 1] - y0
    return np.stack([cos * dx + sin * dy, -sin * dx + cos * dy], axis=-1)


def _window_bounds(pose: np.ndarray) -> np.ndarray:
    """(min_x, min_y, max_x, max_y), global frame, of a square holding the BEV window of ``pose`` with a
    metre to spare: map shapes outside it cannot reach a pixel."""
    x0, y0, heading = (float(v) for v in pose)
    centre_x, centre_y = x0 + np.cos(heading) * BEV_ROWS / 2.0, y0 + np.sin(heading) * BEV_ROWS / 2.0
    reach = float(np.hypot(BEV_ROWS / 2.0, BEV_HALF_WIDTH_M)) + 1.0
    return np.array([centre_x - reach, centre_y - reach, centre_x + reach, centre_y + reach])


def _fill_polygons(edges: np.ndarray, owner: np.ndarray, num_polygons: int) -> np.ndarray:
    """``(32, 64)`` bool: pixels whose centre lies inside any of the polygons whose ring edges, in pixel
    coordinates, are ``edges (E, 2, 2)`` with ``owner (E,)`` the polygon of each (even-odd per polygon).

    Scanline parity: along each row, the edges crossing the row toggle the pixels to the right of the
    crossing; a pixel is inside a polygon when it was toggled an odd number of times."""
    rows = np.arange(BEV_ROWS, dtype=np.float64)[:, None]
    r0, c0, r1, c1 = edges[:, 0, 0], edges[:, 0, 1], edges[:, 1, 0], edges[:, 1, 1]
    crosses = (r0 > rows) != (r1 > rows)  # (rows, E), half-open so a vertex on a row counts once
    row, edge = np.nonzero(crosses)
    column = c0[edge] + (row - r0[edge]) * (c1[edge] - c0[edge]) / (r1[edge] - r0[edge])
    first = np.clip(np.floor(column).astype(np.int64) + 1, 0, BEV_COLUMNS)  # pixels strictly right of it
    toggles = np.zeros((num_polygons, BEV_ROWS, BEV_COLUMNS + 1), dtype=np.int32)
    np.add.at(toggles, (owner[edge], row, first), 1)
    inside = (np.cumsum(toggles, axis=2)[:, :, :BEV_COLUMNS] % 2).astype(bool)
    return inside.any(axis=0)


def _box_mask(boxes: np.ndarray) -> np.ndarray:
    """Pixels covered by ego-frame boxes ``(M, 5)``: centres inside, plus the pixel of each box centre."""
    mask = np.zeros((BEV_ROWS, BEV_COLUMNS), dtype=bool)
    if len(boxes) == 0:
        return mask
    corners = box_corners(boxes[:, :2], boxes[:, 2], boxes[:, 3] / 2.0, boxes[:, 4] / 2.0)  # (M, 4, 2)
    ring = _to_pixels(corners)
    edges = np.stack([ring, np.roll(ring, -1, axis=1)], axis=2).reshape(-1, 2, 2)
    mask |= _fill_polygons(edges, np.repeat(np.arange(len(boxes)), 4), len(boxes))
    row = np.floor(boxes[:, 0]).astype(np.int64)
    column = np.floor(boxes[:, 1] + BEV_HALF_WIDTH_M).astype(np.int64)
    inside = (row >= 0) & (row < BEV_ROWS) & (column >= 0) & (column < BEV_COLUMNS)
    mask[row[inside], column[inside]] = True
    return mask


@dataclass(frozen=True, eq=False)
class _PolygonLayer:
    """The ring edges ``(E, 2, 2)`` of some map polygons (global frame), the polygon of each edge and each
    polygon's bounds ``(K, 4)``, for painting the ones near the ego."""

    edges: np.ndarray
    owner: np.ndarray
    bounds: np.ndarray

    @classmethod
    def of(cls, map_: Map, layers) -> _PolygonLayer:
        polygons = [polygon for layer in layers for _, polygon in map_.polygons_of(layer)]
        rings = [[np.stack([ring, np.roll(ring, -1, axis=0)], axis=1) for ring in p.rings] for p in polygons]
        edges = [np.concatenate(r) for r in rings]
        return cls(
            edges=np.concatenate(edges) if edges else np.zeros((0, 2, 2)),
            owner=np.repeat(np.arange(len(edges)), [len(e) for e in edges]).astype(np.int64),
            bounds=np.array([p.bounds() for p in polygons], dtype=np.float64).reshape(-1, 4),
        )

    def paint(self, pose: np.ndarray) -> np.ndarray:
        near = np.flatnonzero(_overlaps(self.bounds, _window_bounds(pose)))
        if len(near) == 0:
            return np.zeros((BEV_ROWS, BEV_COLUMNS), dtype=bool)
        local = np.full(len(self.bounds), -1, dtype=np.int64)
        local[near] = np.arange(len(near))
        keep = local[self.owner] >= 0
        edges = _to_pixels(_to_ego(pose, self.edges[keep]))
        return _fill_polygons(edges, local[self.owner[keep]], len(near))


@dataclass(frozen=True, eq=False)
class _PolylineLayer:
    """Polyline segments ``(S, 2, 2)`` (global frame), the line of each and each line's bounds ``(L, 4)``."""

    segments: np.ndarray
    owner: np.ndarray
    bounds: np.ndarray

    @classmethod
    def of(cls, lines: list[np.ndarray]) -> _PolylineLayer:
        segments = [np.stack([line[:-1], line[1:]], axis=1) for line in lines]
        return cls(
            segments=np.concatenate(segments) if segments else np.zeros((0, 2, 2)),
            owner=np.repeat(np.arange(len(lines)), [len(s) for s in segments]).astype(np.int64),
            bounds=np.array([[*line.min(axis=0), *line.max(axis=0)] for line in lines]).reshape(-1, 4),
        )

    def paint(self, pose: np.ndarray) -> np.ndarray:
        """Pixels that samples every `CENTRELINE_STEP_M` along the lines fall in."""
        mask = np.zeros((BEV_ROWS, BEV_COLUMNS), dtype=bool)
        near = _overlaps(self.bounds, _window_bounds(pose))
        segments = _to_ego(pose, self.segments[near[self.owner]])
        if len(segments) == 0:
            return mask
        start, delta = segments[:, 0], segments[:, 1] - segments[:, 0]
        samples = np.ceil(np.hypot(delta[:, 0], delta[:, 1]) / CENTRELINE_STEP_M).astype(np.int64) + 1
        segment = np.repeat(np.arange(len(segments)), samples)
        step = np.arange(samples.sum()) - np.repeat(np.cumsum(samples) - samples, samples)
        points = start[segment] + (step / np.maximum(samples[segment] - 1, 1))[:, None] * delta[segment]
        row = np.floor(points[:, 0]).astype(np.int64)
        column = np.floor(points[:, 1] + BEV_HALF_WIDTH_M).astype(np.int64)
        inside = (row >= 0) & (row < BEV_ROWS) & (column >= 0) & (column < BEV_COLUMNS)
        mask[row[inside], column[inside]] = True
        return mask


def _overlaps(bounds: np.ndarray, window: np.ndarray) -> np.ndarray:
    return (
        (bounds[:, 0] <= window[2])
        & (bounds[:, 2] >= window[0])
        & (bounds[:, 1] <= window[3])
        & (bounds[:, 3] >= window[1])
    )


@dataclass(frozen=True, eq=False)
class _MapShapes:
    road: _PolygonLayer
    walkway: _PolygonLayer
    centrelines: _PolylineLayer


_shapes_of_map: weakref.WeakKeyDictionary[Map, _MapShapes] = weakref.WeakKeyDictionary()


def _map_shapes(map_: Map) -> _MapShapes:
    """The map's shapes grouped by class, built once per map (the tokens of a log share their map)."""
    shapes = _shapes_of_map.get(map_)
    if shapes is None:
        shapes = _shapes_of_map[map_] = _MapShapes(
            road=_PolygonLayer.of(map_, ROAD_LAYERS),
            walkway=_PolygonLayer.of(map_, (MapLayer.WALKWAYS,)),
            centrelines=_PolylineLayer.of([lane.centerline for lane in map_.lanes.values()]),
        )
    return shapes


__all__ = [
    "BEV_CLASSES",
    "AgentBoxTargets",
    "BevSemanticTarget",
    "TrajectoryTarget",
    "shared_target_builders",
]
