"""Semantic map: lanes, lane connectors, roadblocks and areas, with nuPlan's layer names.

Everything the scorer needs is here (pdm-score.md §2.2): ROADBLOCK, INTERSECTION and CARPARK_AREA
polygons make the drivable area; LANE and LANE_CONNECTOR polygons drive the multiple-lanes and
oncoming-traffic flags; the lane graph (successors, roadblocks) gives the route and centreline.
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from enum import Enum

import numpy as np

from navsim_lite.errors import SceneLogError


class MapLayer(str, Enum):
    LANE = "LANE"
    LANE_CONNECTOR = "LANE_CONNECTOR"
    ROADBLOCK = "ROADBLOCK"
    ROADBLOCK_CONNECTOR = "ROADBLOCK_CONNECTOR"
    INTERSECTION = "INTERSECTION"
    CARPARK_AREA = "CARPARK_AREA"
    WALKWAYS = "WALKWAYS"
    CROSSWALK = "CROSSWALK"
    STOP_LINE = "STOP_LINE"
    DRIVABLE_AREA = "DRIVABLE_AREA"


LANE_LAYERS = (MapLayer.LANE, MapLayer.LANE_CONNECTOR)
ROADBLOCK_LAYERS = (MapLayer.ROADBLOCK, MapLayer.ROADBLOCK_CONNECTOR)
AREA_LAYERS = (
    MapLayer.INTERSECTION,
    MapLayer.CARPARK_AREA,
    MapLayer.WALKWAYS,
    MapLayer.CROSSWALK,
    MapLayer.STOP_LINE,
    MapLayer.DRIVABLE_AREA,
)
# Layers whose union is the drivable area of NAVSIM's DAC (lanes do not count, pdm-score.md §3.0).
DRIVABLE_LAYERS = (MapLayer.ROADBLOCK, MapLayer.INTERSECTION, MapLayer.CARPARK_AREA, MapLayer.DRIVABLE_AREA)


class BoundaryType(str, Enum):
    """Painted marking along a lane boundary (sensors draw solid/dashed lines from it)."""

    SOLID = "SOLID"
    DASHED = "DASHED"
    NONE = "NONE"  # no marking: junction interiors, kerbs without paint


@dataclass(frozen=True, eq=False)
class Polygon:
    """A simple polygon with optional holes; rings are ``(N, 2)`` float64 and not closed."""

    exterior: np.ndarray
    interiors: tuple[np.ndarray, ...] = ()

    def __post_init__(self):
        object.__setattr__(self, "exterior", _as_ring(self.exterior))
        object.__setattr__(self, "interiors", tuple(_as_ring(r) for r in self.interiors))

    @property
    def rings(self) -> tuple[np.ndarray, ...]:
        return (self.exterior, *self.interiors)

    def bounds(self) -> tuple[float, float, float, float]:
        """(min_x, min_y, max_x, max_y) of the exterior (computed once: route search and map crops ask
        for every polygon of the map per token)."""
        bounds = self.__dict__.get("_bounds")
        if bounds is None:
            lo = self.exterior.min(axis=0)
            hi = self.exterior.max(axis=0)
            bounds = float(lo[0]), float(lo[1]), float(hi[0]), float(hi[1])
            object.__setattr__(self, "_bounds", bounds)
        return bounds


class FlatPolygons(Sequence):
    """A list of `Polygon` held as flat rings (``vertices (V, 2)``, ``ring_sizes (rings,)``, ``ring_counts
    (K,)`` rings per polygon, exterior first), the polygons built on first access: a metric-cache entry
    loads its map crop this way (thousands of rings, half the time of loading an entry if built as
    polygons), and scoring reads only the flat arrays."""

    def __init__(self, vertices: np.ndarray, ring_sizes: np.ndarray, ring_counts: np.ndarray):
        self.vertices, self.ring_sizes, self.ring_counts = vertices, ring_sizes, ring_counts
        self._polygons: list[Polygon] | None = None

    @classmethod
    def of(cls, polygons) -> FlatPolygons:
        """The flat rings of ``polygons`` (a `FlatPolygons` is returned as it is)."""
        if isinstance(polygons, FlatPolygons):
            return polygons
        rings_of = [polygon.rings for polygon in polygons]
        rings = [ring for polygon_rings in rings_of for ring in polygon_rings]
        return cls(
            np.concatenate(rings).astype(np.float64, copy=False) if rings else np.zeros((0, 2)),
            np.fromiter(map(len, rings), dtype=np.int64, count=len(rings)),
            np.fromiter(map(len, rings_of), dtype=np.int64, count=len(rings_of)),
        )

    def __len__(self) -> int:
        return len(self.ring_counts)

    def __getitem__(self, index):
        return self.polygons()[index]

    def polygons(self) -> list[Polygon]:
        if self._polygons is None:
            bounds = np.concatenate([[0], np.cumsum(self.ring_sizes)])
            rings = [self.vertices[bounds[i] : bounds[i + 1]] for i in range(len(bounds) - 1)]
            out, r = [], 0
            for count in self.ring_counts:
                out.append(Polygon(rings[r], tuple(rings[r + 1 : r + count])))
                r += count
            self._polygons = out
        return self._polygons


def _as_ring(points) -> np.ndarray:
    ring = np.asarray(points, dtype=np.float64).reshape(-1, 2)
    if len(ring) > 3 and np.array_equal(ring[0], ring[-1]):
        ring = ring[:-1]
    return ring


@dataclass(eq=False)
class Lane:
    """A lane (inside a roadblock) or lane connector (inside a roadblock connector)."""

    id: str
    layer: MapLayer  # LANE or LANE_CONNECTOR
    roadblock_id: str
    centerline: np.ndarray  # (N, 2), in driving direction
    left_boundary: np.ndarray  # (M, 2)
    right_boundary: np.ndarray  # (K, 2)
    polygon: Polygon
    successors: tuple[str, ...] = ()
    predecessors: tuple[str, ...] = ()
    speed_limit: float | None = None  # m/s
    left_neighbor: str | None = None  # adjacent same-direction lane to the left, if any
    right_neighbor: str | None = None
    traffic_light_id: str | None = None  # lane connectors controlled by a signal
    left_boundary_type: BoundaryType = BoundaryType.NONE
    right_boundary_type: BoundaryType = BoundaryType.NONE

    def __post_init__(self):
        self.layer = MapLayer(self.layer)
        self.centerline = np.asarray(self.centerline, dtype=np.float64).reshape(-1, 2)
        self.left_boundary = np.asarray(self.left_boundary, dtype=np.float64).reshape(-1, 2)
        self.right_boundary = np.asarray(self.right_boundary, dtype=np.float64).reshape(-1, 2)
        self.successors = tuple(self.successors)
        self.predecessors = tuple(self.predecessors)
        self.left_boundary_type = BoundaryType(self.left_boundary_type)
        self.right_boundary_type = BoundaryType(self.right_boundary_type)

    @property
    def length(self) -> float:
        return float(np.linalg.norm(np.diff(self.centerline, axis=0), axis=1).sum())


@dataclass(eq=False)
class Roadblock:
    """A group of same-direction lanes (ROADBLOCK) or the lane connectors of one junction approach
    (ROADBLOCK_CONNECTOR)."""

    id: str
    layer: MapLayer  # ROADBLOCK or ROADBLOCK_CONNECTOR
    lane_ids: tuple[str, ...]
    polygon: Polygon
    successors: tuple[str, ...] = ()
    predecessors: tuple[str, ...] = ()
    intersection_id: str | None = None  # connectors: the junction they cross

    def __post_init__(self):
        self.layer = MapLayer(self.layer)
        self.lane_ids = tuple(self.lane_ids)
        self.successors = tuple(self.successors)
        self.predecessors = tuple(self.predecessors)


@dataclass(eq=False)
class MapArea:
    """Intersections, car parks, walkways, crosswalks, stop lines (and explicit drivable areas)."""

    id: str
    layer: MapLayer
    polygon: Polygon
    lane_id: str | None = None  # stop lines: the lane they stop

    def __post_init__(self):
        self.layer = MapLayer(self.layer)


@dataclass(eq=False)
class Map:
    name: str
    lanes: dict[str, Lane] = field(default_factory=dict)
    roadblocks: dict[str, Roadblock] = field(default_factory=dict)
    areas: dict[str, MapArea] = field(default_factory=dict)

    @classmethod
    def build(
        cls, name: str, lanes: Iterable[Lane], roadblocks: Iterable[Roadblock], areas: Iterable[MapArea] = ()
    ) -> Map:
        return cls(
            name=name,
            lanes={lane.id: lane for lane in lanes},
            roadblocks={rb.id: rb for rb in roadblocks},
            areas={a.id: a for a in areas},
        )

    def areas_of(self, layer: MapLayer | str) -> list[MapArea]:
        layer = MapLayer(layer)
        return [a for a in self.areas.values() if a.layer == layer]

    def polygons_of(self, layer: MapLayer | str) -> list[tuple[str, Polygon]]:
        """(id, polygon) of every map element in ``layer``."""
        layer = MapLayer(layer)
        if layer in LANE_LAYERS:
            return [(lane.id, lane.polygon) for lane in self.lanes.values() if lane.layer == layer]
        if layer in ROADBLOCK_LAYERS:
            return [(rb.id, rb.polygon) for rb in self.roadblocks.values() if rb.layer == layer]
        return [(a.id, a.polygon) for a in self.areas.values() if a.layer == layer]

    def lanes_of_roadblocks(self, roadblock_ids: Iterable[str]) -> list[Lane]:
        return [self.lanes[lane_id] for rb_id in roadblock_ids for lane_id in self.roadblocks[rb_id].lane_ids]

    def bounds(self) -> tuple[float, float, float, float]:
        rings = [rb.polygon.exterior for rb in self.roadblocks.values()]
        rings += [a.polygon.exterior for a in self.areas.values()]
        if not rings:
            return 0.0, 0.0, 0.0, 0.0
        pts = np.concatenate(rings)
        lo, hi = pts.min(axis=0), pts.max(axis=0)
        return float(lo[0]), float(lo[1]), float(hi[0]), float(hi[1])

    def validate(self, source: str = "<map>") -> None:
        """Raise `SceneLogError` for a referenced but undefined id, a bad layer or non-finite geometry."""
        where = f"map {self.name!r}"
        for lane in self.lanes.values():
            at = f"{where} lane {lane.id!r}"
            _check_layer(source, at, lane.layer, LANE_LAYERS)
            _check_refs(source, f"{at}.roadblock_id", [lane.roadblock_id], self.roadblocks, "roadblock")
            _check_refs(source, f"{at}.successors", lane.successors, self.lanes, "lane")
            _check_refs(source, f"{at}.predecessors", lane.predecessors, self.lanes, "lane")
            for attr in ("left_neighbor", "right_neighbor"):
                _check_refs(source, f"{at}.{attr}", [getattr(lane, attr)], self.lanes, "lane")
            for attr in ("centerline", "left_boundary", "right_boundary"):
                _check_points(source, f"{at}.{attr}", getattr(lane, attr), minimum=2)
            _check_polygon(source, f"{at}.polygon", lane.polygon)
        for rb in self.roadblocks.values():
            at = f"{where} roadblock {rb.id!r}"
            _check_layer(source, at, rb.layer, ROADBLOCK_LAYERS)
            _check_refs(source, f"{at}.lane_ids", rb.lane_ids, self.lanes, "lane")
            _check_refs(source, f"{at}.successors", rb.successors, self.roadblocks, "roadblock")
            _check_refs(source, f"{at}.predecessors", rb.predecessors, self.roadblocks, "roadblock")
            _check_refs(source, f"{at}.intersection_id", [rb.intersection_id], self.areas, "area")
            _check_polygon(source, f"{at}.polygon", rb.polygon)
        for area in self.areas.values():
            at = f"{where} area {area.id!r}"
            _check_layer(source, at, area.layer, AREA_LAYERS)
            _check_refs(source, f"{at}.lane_id", [area.lane_id], self.lanes, "lane")
            _check_polygon(source, f"{at}.polygon", area.polygon)


def _check_layer(source: str, where: str, layer: MapLayer, allowed: tuple[MapLayer, ...]) -> None:
    if layer not in allowed:
        names = ", ".join(a.value for a in allowed)
        raise SceneLogError(source, f"{where}.layer", f"layer {layer.value} is not one of {names}")


def _check_refs(source: str, where: str, refs: Iterable[str | None], defined: dict, kind: str) -> None:
    for ref in refs:
        if ref is not None and ref not in defined:
            raise SceneLogError(source, where, f"{kind} {ref!r} is not defined")


def _check_points(source: str, where: str, points: np.ndarray, minimum: int) -> None:
    if len(points) < minimum:
        raise SceneLogError(source, where, f"needs at least {minimum} points, has {len(points)}")
    if not np.isfinite(points).all():
        raise SceneLogError(source, where, "contains NaN or inf")


def _check_polygon(source: str, where: str, polygon: Polygon) -> None:
    _check_points(source, f"{where}.exterior", polygon.exterior, minimum=3)
    for i, ring in enumerate(polygon.interiors):
        _check_points(source, f"{where}.interiors[{i}]", ring, minimum=3)
