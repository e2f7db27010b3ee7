"""What the scorer needs of one scene (the metric-cache content), and how it is built from a log's scene:
map polygons, route, centreline and the 10 Hz observations of the other road users. Plain numpy; no
torch, no agents, no planner.

The metric cache builds it with the logged future objects, PDM-Closed with its constant-velocity forecast
(`build_scoring_scene`); `ScoringScene.from_case` reads a parity case (`navsim_lite.scoring.cases`).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from navsim_lite.errors import InputError
from navsim_lite.geometry.boxes import ego_box
from navsim_lite.geometry.se2 import wrap_angle
from navsim_lite.scene.map import Map, MapLayer, Polygon
from navsim_lite.scene.vehicle import PACIFICA, VehicleParameters

MAP_RADIUS = 100.0  # m: half-size of the map crop around the ego centre (NAVSIM's map and object radius)


@dataclass(eq=False)
class MapPolygons:
    """``K`` map polygons: ids ``(K,)`` str, nuPlan layer names ``(K,)`` str, and the polygons."""

    ids: np.ndarray
    layers: np.ndarray
    polygons: list[Polygon]
    _index: object = field(default=None, repr=False)

    def __post_init__(self):
        self.ids = np.asarray(self.ids, dtype=object).astype(str)
        self.layers = np.asarray(self.layers, dtype=object).astype(str)
        if not len(self.ids) == len(self.layers) == len(self.polygons):
            raise InputError(
                f"map: {len(self.ids)} ids, {len(self.layers)} layers and {len(self.polygons)} polygons differ"
            )

    def __len__(self) -> int:
        return len(self.ids)

    def __getstate__(self):
        # The containment index is a cache: rebuilt on demand, never stored.
        return {k: v for k, v in self.__dict__.items() if k != "_index"}

    def __setstate__(self, state):
        self.__dict__.update(state)
        self._index = None

    @property
    def index(self):
        """The (lazily built, cached) strict point-in-polygon index over all polygons."""
        if self._index is None:
            from navsim_lite.geometry.polygons import PolygonIndex

            self._index = PolygonIndex(self.polygons)
        return self._index

    def indices_of(self, layers) -> np.ndarray:
        names = [layer.value if isinstance(layer, MapLayer) else str(layer) for layer in layers]
        return np.flatnonzero(np.isin(self.layers, names))


@dataclass(eq=False)
class Observations:
    """``N`` observed objects over ``F`` 10 Hz frames from t0 (51 frames in v1.1 = 0..5 s).

    tokens ``(N,)`` str; types ``(N,)`` int `TrackType` (of the first sighting); boxes ``(F, N, 6)``
    (x, y, heading, length, width, height of the global box centre); velocities ``(F, N, 2)`` global;
    present ``(F, N)`` bool."""

    tokens: np.ndarray
    types: np.ndarray
    boxes: np.ndarray
    velocities: np.ndarray
    present: np.ndarray

    def __post_init__(self):
        self.tokens = np.asarray(self.tokens, dtype=object).astype(str).reshape(-1)
        self.types = np.asarray(self.types, dtype=np.int64).reshape(-1)
        self.boxes = np.asarray(self.boxes, dtype=np.float64)
        self.velocities = np.asarray(self.velocities, dtype=np.float64)
        self.present = np.asarray(self.present, dtype=bool)
        frames = self.present.shape[0]
        n = len(self.tokens)
        if self.boxes.shape != (frames, n, 6) or self.velocities.shape != (frames, n, 2):
            raise InputError(
                f"observations: boxes {self.boxes.shape} / velocities {self.velocities.shape} do not match "
                f"{frames} frames x {n} objects"
            )

    @property
    def num_frames(self) -> int:
        return self.present.shape[0]

    def first_sighting(self) -> np.ndarray:
        """Frame index ``(N,)`` of each object's first appearance (NAVSIM's "unique object")."""
        return np.argmax(self.present, axis=0)

    def first_speed(self) -> np.ndarray:
        """Speed ``(N,)`` of each object at its first sighting, which decides "stopped track"."""
        first = self.first_sighting()
        velocity = self.velocities[first, np.arange(len(self.tokens))]
        return np.hypot(velocity[:, 0], velocity[:, 1])


@dataclass(eq=False)
class HumanHistory:
    """The logged ego past for v2 history comfort: states ``(H, 11)`` at 0.1 s steps before t0."""

    states: np.ndarray


@dataclass(eq=False)
class ScoringScene:
    name: str
    timestamp_us: int
    ego_rear_axle: np.ndarray  # (3,) global
    ego_velocity: np.ndarray  # (2,) ego frame
    ego_acceleration: np.ndarray  # (2,) ego frame
    map: MapPolygons
    route_lane_ids: tuple[str, ...]
    centerline: np.ndarray  # (C, 3) global x, y, heading
    observations: Observations
    red_light_lane_ids: list[frozenset[str]] | None = None  # per 10 Hz step (v2 TLC)
    human_history: HumanHistory | None = None  # v2 HC
    # The box the scorer checks (DAC, NC, TTC): the log's ego (`Log.vehicle`), which is NAVSIM's
    # Pacifica for synthetic and OpenScene logs and for every parity case, and the recorded car's own
    # box for the CommonRoad and ScenarioNet imports (their log metadata says so, ``scored_ego_box``).
    vehicle: VehicleParameters = PACIFICA

    def __getstate__(self):
        # The scorer caches its packed arrays on the scene (`navsim_lite.scoring.pack`); they are not content.
        return {k: v for k, v in self.__dict__.items() if not k.startswith("_scoring")}

    @classmethod
    def from_case(cls, case: dict, source: str = "<case>") -> ScoringScene:
        """Parse a parity case (``navsim-v1.1-pdms-case/1``); errors name ``source``, the field and value."""
        from navsim_lite.scoring.cases import scene_from_case

        return scene_from_case(case, source)


def _overlaps_square(polygon: Polygon, centre: np.ndarray, half_size: float) -> bool:
    """Bounding-box overlap with the axis-aligned square (nuPlan's proximal query, by bounds)."""
    min_x, min_y, max_x, max_y = polygon.bounds()
    return not (
        max_x < centre[0] - half_size
        or min_x > centre[0] + half_size
        or max_y < centre[1] - half_size
        or min_y > centre[1] + half_size
    )


def map_polygons_near(
    map_: Map, centre: np.ndarray, radius: float = MAP_RADIUS
) -> list[tuple[str, str, Polygon]]:
    """(id, layer, polygon) of what NAVSIM's ``PDMDrivableMap`` keeps within the square of half-size
    ``radius`` around ``centre`` (pdm-score.md §2.2): ROADBLOCKs and their LANEs, the LANE_CONNECTORs
    of ROADBLOCK_CONNECTORs, INTERSECTIONs and CARPARK_AREAs. Sorted by layer then id, so the output
    is deterministic."""
    out: list[tuple[str, str, Polygon]] = []
    for rb in map_.roadblocks.values():
        if not _overlaps_square(rb.polygon, centre, radius):
            continue
        if rb.layer == MapLayer.ROADBLOCK:
            out.append((rb.id, MapLayer.ROADBLOCK.value, rb.polygon))
        for lane_id in rb.lane_ids:
            lane = map_.lanes[lane_id]
            out.append((lane.id, lane.layer.value, lane.polygon))
    for layer in (MapLayer.INTERSECTION, MapLayer.CARPARK_AREA):
        for area in map_.areas_of(layer):
            if _overlaps_square(area.polygon, centre, radius):
                out.append((area.id, layer.value, area.polygon))
    return sorted(out, key=lambda item: (item[1], item[0]))


def ego_centre(scene) -> np.ndarray:
    """``(2,)`` the ego box centre of a log `Scene` at its current frame."""
    return ego_box(scene.current_pose, scene.vehicle)[:2]


def build_scoring_scene(scene, route_lane_ids, centerline_poses: np.ndarray, objects) -> ScoringScene:
    """The `ScoringScene` of a log `Scene` at its current frame: the map crop around the ego, the route lane
    ids, the centreline poses ``(C, 3)`` (headings wrapped here) and ``objects`` as the observation (any
    object with ``tokens``, ``types``, ``boxes``, ``velocities`` and ``present``, e.g. the planner's
    ``ObjectFrames``: the logged future for the metric cache, the forecast for PDM-Closed)."""
    polygons = map_polygons_near(scene.map, ego_centre(scene))
    centerline = np.array(centerline_poses, dtype=np.float64)
    centerline[:, 2] = wrap_angle(centerline[:, 2])
    i = scene.current_index
    return ScoringScene(
        name=scene.token,
        timestamp_us=int(scene.timestamps_us[i]),
        ego_rear_axle=scene.current_pose.copy(),
        ego_velocity=np.array([scene.ego.vx[i], scene.ego.vy[i]]),
        ego_acceleration=np.array([scene.ego.ax[i], scene.ego.ay[i]]),
        map=MapPolygons(
            ids=np.array([p[0] for p in polygons], dtype=str),
            layers=np.array([p[1] for p in polygons], dtype=str),
            polygons=[p[2] for p in polygons],
        ),
        route_lane_ids=tuple(route_lane_ids),
        centerline=centerline,
        observations=Observations(
            tokens=objects.tokens,
            types=objects.types,
            boxes=objects.boxes,
            velocities=objects.velocities,
            present=objects.present,
        ),
        vehicle=scene.vehicle,
    )
