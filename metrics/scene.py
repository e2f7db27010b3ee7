"""What the scorer needs of one scene (the metric-cache content): map polygons, route, centreline and the
10 Hz observations of the other road users. Plain numpy; no torch, no agents.

`ScoringScene.from_case` reads the parity case format of ../shared/parity/README.md, with either 10 Hz
``observations`` or 2 Hz ``annotations_2hz`` (interpolated the way NAVSIM's metric cache does it).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from navsim_lite.errors import InputError
from navsim_lite.geometry.se2 import rotate_vectors
from navsim_lite.scene.map import MapLayer, Polygon
from navsim_lite.scene.tracks import TrackType

CASE_FORMAT = "navsim-v1.1-pdms-case/1"
OBSERVATION_FRAMES = 51  # 10 Hz, 0..5 s (v1.1 cache)
ANNOTATION_FRAMES = 11  # 2 Hz, 0..5 s
_MAP_LAYERS = {layer.value for layer in MapLayer}
MAX_TIMESTAMP_US = 2**62  # int64 microseconds, with room for the simulated horizon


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
        # The containment index and band structures are caches: rebuilt on demand, never stored.
        return {k: v for k, v in self.__dict__.items() if k not in ("_index", "_bands")}

    def __setstate__(self, state):
        self.__dict__.update(state)
        self._index = None
        self._bands = None

    @property
    def bands(self) -> list:
        """Per-polygon band structures for the exact containment test (computed once per map)."""
        if getattr(self, "_bands", None) is None:
            from navsim_lite.geometry.polygons import polygon_bands

            self._bands = [polygon_bands(p) for p in self.polygons]
        return self._bands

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

    def __getstate__(self):
        # The scorer caches its packed arrays on the scene (`navsim_lite.scoring`); they are not content.
        return {k: v for k, v in self.__dict__.items() if not k.startswith("_scoring")}

    @classmethod
    def from_case(cls, case: dict, source: str = "<case>") -> ScoringScene:
        """Parse a parity case (``navsim-v1.1-pdms-case/1``); errors name ``source``, the field and value."""
        return _CaseReader(case, str(source)).scene()


def _interp1d_linear(times: np.ndarray, values: np.ndarray, at: float) -> np.ndarray:
    """scipy ``interp1d(kind='linear')`` at one time (same arithmetic)."""
    hi = int(np.clip(np.searchsorted(times, at), 1, len(times) - 1))
    lo = hi - 1
    slope = (values[hi] - values[lo]) / (times[hi] - times[lo])
    return slope * (at - times[lo]) + values[lo]


class _CaseReader:
    def __init__(self, case: dict, source: str):
        if not isinstance(case, dict):
            raise InputError(f"{source}: a case must be a JSON object, got {type(case).__name__}")
        self.case = case
        self.source = source

    def fail(self, where: str, problem: str):
        raise InputError(f"{self.source}: {where}: {problem}")

    def required(self, key: str):
        if key not in self.case:
            self.fail(key, "missing required key")
        return self.case[key]

    def array(self, value, where: str, shape_tail: tuple[int, ...], min_rows: int = 1) -> np.ndarray:
        try:
            array = np.asarray(value, dtype=np.float64)
        except (TypeError, ValueError):
            self.fail(where, f"not numeric: {str(value)[:80]}")
        if array.ndim != 1 + len(shape_tail) or array.shape[1:] != shape_tail or len(array) < min_rows:
            self.fail(
                where, f"expected shape (>={min_rows}, {', '.join(map(str, shape_tail))}), got {array.shape}"
            )
        if not np.isfinite(array).all():
            bad = tuple(int(i) for i in np.argwhere(~np.isfinite(array))[0])
            self.fail(f"{where}{list(bad)}", f"non-finite value {float(array[bad])!r}")
        return array

    def vector(self, value, where: str, size: int) -> np.ndarray:
        array = self.array([value], where, (size,))
        return array[0]

    def scene(self) -> ScoringScene:
        case = self.case
        if "format" in case and case["format"] != CASE_FORMAT:
            self.fail("format", f"unsupported {case['format']!r}, expected {CASE_FORMAT!r}")
        timestamp = case.get("timestamp_us", 0)
        if (
            isinstance(timestamp, bool)
            or not isinstance(timestamp, int)
            or not 0 <= timestamp < MAX_TIMESTAMP_US
        ):
            self.fail(
                "timestamp_us",
                f"must be an integer number of microseconds in [0, 2**62), got {str(timestamp)[:40]!r}",
            )
        ego = self.required("ego")
        if not isinstance(ego, dict):
            self.fail("ego", "must be an object")
        rear_axle = self.vector(ego.get("rear_axle"), "ego.rear_axle", 3)
        velocity = self.vector(ego.get("velocity", [0.0, 0.0]), "ego.velocity", 2)
        acceleration = self.vector(ego.get("acceleration", [0.0, 0.0]), "ego.acceleration", 2)
        frame = ego.get("vector_frame", "ego")
        if frame == "global":
            velocity = rotate_vectors(velocity, -rear_axle[2])
            acceleration = rotate_vectors(acceleration, -rear_axle[2])
        elif frame != "ego":
            self.fail("ego.vector_frame", f"must be 'ego' or 'global', got {frame!r}")
        route = self.required("route_lane_ids")
        if not isinstance(route, list) or not all(isinstance(r, str) for r in route):
            self.fail("route_lane_ids", "must be a list of strings")
        centerline = self.array(self.required("centerline"), "centerline", (3,), min_rows=2)
        has_obs, has_ann = "observations" in case, "annotations_2hz" in case
        if has_obs == has_ann:
            self.fail("observations", "exactly one of 'observations' and 'annotations_2hz' is required")
        if has_obs:
            observations = self.observations_10hz(case["observations"])
        else:
            observations = self.observations_2hz(case["annotations_2hz"])
        return ScoringScene(
            name=str(case.get("name", self.source)),
            timestamp_us=int(timestamp),
            ego_rear_axle=rear_axle,
            ego_velocity=velocity,
            ego_acceleration=acceleration,
            map=self.map_polygons(self.required("map")),
            route_lane_ids=tuple(route),
            centerline=centerline,
            observations=observations,
        )

    def map_polygons(self, value) -> MapPolygons:
        if not isinstance(value, dict) or not isinstance(value.get("polygons"), list):
            self.fail("map", "must be an object with a 'polygons' list")
        ids, layers, polygons = [], [], []
        for k, item in enumerate(value["polygons"]):
            where = f"map.polygons[{k}]"
            if not isinstance(item, dict):
                self.fail(where, "must be an object")
            if not isinstance(item.get("id"), str):
                self.fail(f"{where}.id", f"must be a string, got {item.get('id')!r}")
            if not isinstance(item.get("type"), str):
                self.fail(f"{where}.type", f"must be a layer name, got {item.get('type')!r}")
            exterior = self.array(item.get("exterior"), f"{where}.exterior", (2,), min_rows=3)
            interiors = [
                self.array(ring, f"{where}.interiors[{i}]", (2,), min_rows=3)
                for i, ring in enumerate(item.get("interiors") or [])
            ]
            ids.append(item["id"])
            layers.append(item["type"])
            polygons.append(Polygon(exterior, tuple(interiors)))
        return MapPolygons(np.array(ids, dtype=object), np.array(layers, dtype=object), polygons)

    def frame_objects(self, frames, key: str, expected: int):
        if not isinstance(frames, list) or len(frames) != expected:
            got = len(frames) if isinstance(frames, list) else type(frames).__name__
            self.fail(key, f"expected a list of exactly {expected} frames, got {got}")
        parsed = []
        for f, frame in enumerate(frames):
            if not isinstance(frame, list):
                self.fail(f"{key}[{f}]", "must be a list of objects")
            seen = set()
            objects = []
            for o, item in enumerate(frame):
                where = f"{key}[{f}][{o}]"
                if not isinstance(item, dict) or not isinstance(item.get("token"), str):
                    self.fail(where, "must be an object with a string 'token'")
                token = item["token"]
                if token in seen:
                    self.fail(f"{where}.token", f"{token!r} appears twice in one frame")
                seen.add(token)
                type_name = item.get("type")
                if type_name not in TrackType.__members__:
                    self.fail(f"{where}.type", f"unknown track type {type_name!r}")
                box = self.vector(item.get("box"), f"{where}.box", 6)
                if box[3] <= 0 or box[4] <= 0:
                    self.fail(f"{where}.box", f"length and width must be positive, got {box[3:5].tolist()}")
                velocity = self.vector(item.get("velocity", [0.0, 0.0]), f"{where}.velocity", 2)
                objects.append((token, int(TrackType[type_name]), box, velocity))
            parsed.append(objects)
        return parsed

    @staticmethod
    def _token_order(frames) -> dict[str, int]:
        order: dict[str, int] = {}
        for frame in frames:
            for token, *_ in frame:
                order.setdefault(token, len(order))
        return order

    def observations_10hz(self, frames) -> Observations:
        parsed = self.frame_objects(frames, "observations", OBSERVATION_FRAMES)
        order = self._token_order(parsed)
        n = len(order)
        boxes = np.zeros((OBSERVATION_FRAMES, n, 6))
        velocities = np.zeros((OBSERVATION_FRAMES, n, 2))
        present = np.zeros((OBSERVATION_FRAMES, n), dtype=bool)
        types = np.zeros(n, dtype=np.int64)
        for f, frame in enumerate(parsed):
            for token, type_id, box, velocity in frame:
                j = order[token]
                if not present[:, j].any():
                    types[j] = type_id
                boxes[f, j], velocities[f, j], present[f, j] = box, velocity, True
        return Observations(list(order), types, boxes, velocities, present)

    def observations_2hz(self, frames) -> Observations:
        """NAVSIM's ``_interpolate_gt_observation``: per track (t, x, y, heading, vx, vy) samples at 2 Hz,
        heading unwrapped, linear interpolation at 0.1 s inside [first, last] sighting; dimensions, type and
        (for single sightings) the whole object come from the first sighting; static types have zero
        velocity."""
        parsed = self.frame_objects(frames, "annotations_2hz", ANNOTATION_FRAMES)
        order = self._token_order(parsed)
        n = len(order)
        sample_times = np.arange(0, ANNOTATION_FRAMES, 1, dtype=float) * 0.5
        samples: dict[str, list] = {token: [] for token in order}
        first: dict[str, tuple] = {}
        for time_s, frame in zip(sample_times, parsed, strict=True):
            for token, type_id, box, velocity in frame:
                first.setdefault(token, (type_id, box, velocity))
                moving = TrackType(first[token][0]) in _AGENT_TYPE_SET
                samples[token].append([time_s, *box[:3], *(velocity if moving else (0.0, 0.0))])
        step_times = np.arange(0, OBSERVATION_FRAMES, 1, dtype=float) * 0.1
        boxes = np.zeros((OBSERVATION_FRAMES, n, 6))
        velocities = np.zeros((OBSERVATION_FRAMES, n, 2))
        present = np.zeros((OBSERVATION_FRAMES, n), dtype=bool)
        types = np.zeros(n, dtype=np.int64)
        for token, j in order.items():
            type_id, first_box, first_velocity = first[token]
            types[j] = type_id
            states = np.array(samples[token], dtype=np.float64)
            times, values = states[:, 0], states[:, 1:].copy()
            values[:, 2] = np.unwrap(values[:, 2], axis=0)
            if times[0] == times[-1]:
                boxes[:, j], velocities[:, j], present[:, j] = first_box, first_velocity, True
                continue
            for f, t in enumerate(step_times):
                if times[0] <= t <= times[-1]:
                    state = _interp1d_linear(times, values, t)
                    heading = float(
                        np.arctan2(np.sin(state[2]), np.cos(state[2]))
                    )  # NAVSIM's normalize_angle
                    boxes[f, j] = (state[0], state[1], heading, *first_box[3:])
                    velocities[f, j] = state[3:5]
                    present[f, j] = True
        return Observations(list(order), types, boxes, velocities, present)


_AGENT_TYPE_SET = frozenset({TrackType.VEHICLE, TrackType.PEDESTRIAN, TrackType.BICYCLE, TrackType.EGO})
