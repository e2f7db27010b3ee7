"""Parity cases (../shared/parity/README.md): reading a case into a `ScoringScene`, scoring it as NAVSIM's
``pdm_score`` does, and comparing the record with an official ``.out.json``; `score-cases` is their CLI.

A case holds the ego state, the map polygons, the route and centreline, the other road users as 10 Hz
``observations`` or 2 Hz ``annotations_2hz`` (interpolated the way NAVSIM's metric cache does it), the
agent's plan and the PDM-Closed trajectory.
"""

from __future__ import annotations

import numpy as np

from navsim_lite.errors import InputError
from navsim_lite.geometry.se2 import normalize_angle, rotate_vectors
from navsim_lite.metrics.comfort import COMFORT_CHECKS
from navsim_lite.scene.map import Polygon
from navsim_lite.scene.tracks import TrackType
from navsim_lite.scoring.driver import scene_initial_state, score_states
from navsim_lite.scoring.results import V1_COLUMNS, ScoreResult
from navsim_lite.scoring.scoring_scene import MapPolygons, Observations, ScoringScene
from navsim_lite.simulation import global_poses_to_reference, plan_to_reference, simulate, validate_plans
from navsim_lite.simulation.state import STATE_FIELDS

CASE_FORMAT = "navsim-v1.1-pdms-case/1"
CASE_OUTPUT_FORMAT = "navsim-lite-score-cases/1"
OBSERVATION_FRAMES = 51  # 10 Hz, 0..5 s (v1.1 cache)
ANNOTATION_FRAMES = 11  # 2 Hz, 0..5 s
MAX_TIMESTAMP_US = 2**62  # int64 microseconds, with room for the simulated horizon
MIN_INTERVAL_S, MAX_INTERVAL_S = 0.01, 10.0  # a plan's pose spacing: bounds keep its resampling small


def scene_from_case(case: dict, source: str = "<case>") -> ScoringScene:
    """Parse a parity case (``navsim-v1.1-pdms-case/1``); errors name ``source``, the field and value."""
    return _CaseReader(case, str(source)).scene()


_AREA_NAMES = ("multiple_lanes", "non_drivable_area", "oncoming_traffic")


def case_from_scene(
    scene: ScoringScene,
    plan: np.ndarray,
    interval_s: float,
    reference_poses: np.ndarray,
    reference_interval_s: float = 0.1,
    description: str = "",
) -> dict:
    """The parity case (``navsim-v1.1-pdms-case/1``) of a `ScoringScene`: what `scene_from_case` reads
    back into the same scene. ``plan (N, 3)``: the agent's poses in the ego frame at ``interval_s``;
    ``reference_poses (M, 3)``: the global PDM-Closed poses at ``reference_interval_s`` from t0.

    Floats are written as Python floats, whose JSON ``repr`` round-trips exactly. Objects keep their
    per-frame boxes and velocities; the type written is the scene's (the first sighting's), which the
    reader takes again from the object's first frame. The ego box is implicit in the format (NAVSIM's
    Pacifica)."""
    obs = scene.observations
    type_names = [TrackType(int(t)).name for t in obs.types]
    frames = []
    for f in range(obs.num_frames):
        frames.append([
            {"token": str(obs.tokens[n]), "type": type_names[n], "box": obs.boxes[f, n].tolist(),
             "velocity": obs.velocities[f, n].tolist()}
            for n in np.flatnonzero(obs.present[f])
        ])  # fmt: skip
    polygons = [
        {"id": str(polygon_id), "type": str(layer), "exterior": polygon.exterior.tolist(),
         "interiors": [ring.tolist() for ring in polygon.interiors]}
        for polygon_id, layer, polygon in zip(scene.map.ids, scene.map.layers, scene.map.polygons, strict=True)
    ]  # fmt: skip
    return {
        "format": CASE_FORMAT,
        "name": scene.name,
        "description": description,
        "timestamp_us": int(scene.timestamp_us),
        "ego": {
            "rear_axle": np.asarray(scene.ego_rear_axle, dtype=np.float64).tolist(),
            "velocity": np.asarray(scene.ego_velocity, dtype=np.float64).tolist(),
            "acceleration": np.asarray(scene.ego_acceleration, dtype=np.float64).tolist(),
            "vector_frame": "ego",
        },
        "agent_trajectory": {
            "interval_length": float(interval_s),
            "poses": np.asarray(plan, dtype=np.float64).tolist(),
        },
        "pdm_closed_trajectory": {
            "interval_length": float(reference_interval_s),
            "poses": np.asarray(reference_poses, dtype=np.float64).tolist(),
        },
        "map": {"polygons": polygons},
        "route_lane_ids": [str(lane) for lane in scene.route_lane_ids],
        "centerline": np.asarray(scene.centerline, dtype=np.float64).tolist(),
        "observations": frames,
    }


def _finite_or_none(value: float) -> float | None:
    return float(value) if np.isfinite(value) else None


def _states_dict(states: np.ndarray) -> dict[str, list[float]]:
    return {name: states[:, i].tolist() for i, name in enumerate(STATE_FIELDS)}


def _proposal_block(result: ScoreResult, row: int, reference: np.ndarray) -> dict:
    metrics = {name: float(getattr(result, name)[row]) for name in V1_COLUMNS}
    return {
        "metrics": metrics,
        "progress_raw_m": float(result.progress_raw_m[row]),
        "multiplier_product": float(result.no_at_fault_collisions[row] * result.drivable_area_compliance[row]),
        "time_to_at_fault_collision_s": _finite_or_none(result.time_to_at_fault_collision_s[row]),
        "time_to_ttc_infraction_s": _finite_or_none(result.time_to_ttc_infraction_s[row]),
        "comfort_checks": dict(zip(COMFORT_CHECKS, map(bool, result.comfort_checks[row]), strict=True)),
        "ego_areas": {name: result.ego_areas[row, :, i].tolist() for i, name in enumerate(_AREA_NAMES)},
        "reference_states": {"x": reference[:, 0].tolist(), "y": reference[:, 1].tolist(), "heading": reference[:, 2].tolist()},
        "simulated_states": _states_dict(result.simulated_states[row]),
        "explanations": [e.as_dict() for e in result.explanations[row]],
    }  # fmt: skip


def score_case(case: dict, source: str = "<case>", profile="navsim-v1.1") -> dict:
    """Score one parity case (../shared/parity/README.md format) as NAVSIM's ``pdm_score`` does: the
    PDM-Closed trajectory and the agent plan as a batch of two. Returns the output record, with the key
    names of the official ``.out.json`` (``agent``, ``simulated_states``, ``proposals``)."""
    scene = scene_from_case(case, source)
    agent = case.get("agent_trajectory")
    reference = case.get("pdm_closed_trajectory")
    for key, value in (("agent_trajectory", agent), ("pdm_closed_trajectory", reference)):
        if not isinstance(value, dict) or "poses" not in value:
            raise InputError(f"{source}: {key}: missing or without 'poses'")
    plan, valid, reasons = validate_plans(agent["poses"], f"{source}: agent_trajectory.poses")
    if not valid.all():
        raise InputError(reasons[0])
    interval = agent.get("interval_length", 0.5)
    reference_interval = reference.get("interval_length", 0.1)
    for key, value in (("agent_trajectory", interval), ("pdm_closed_trajectory", reference_interval)):
        if (
            isinstance(value, bool)
            or not isinstance(value, int | float)
            or not MIN_INTERVAL_S <= value <= MAX_INTERVAL_S
        ):
            raise InputError(
                f"{source}: {key}.interval_length: must be a number of seconds in "
                f"[{MIN_INTERVAL_S:g}, {MAX_INTERVAL_S:g}], got {value!r}"
            )
    reference_poses = (
        np.asarray(reference["poses"], dtype=np.float64) if _numeric(reference["poses"]) else None
    )
    if reference_poses is None or reference_poses.ndim != 2 or reference_poses.shape[1] != 3:
        raise InputError(f"{source}: pdm_closed_trajectory.poses: expected a list of [x, y, heading]")
    references = np.concatenate(
        [
            global_poses_to_reference(reference_poses[None], reference_interval, scene.timestamp_us, profile),
            plan_to_reference(scene.ego_rear_axle, plan, interval, scene.timestamp_us, profile),
        ]
    )
    states = simulate(scene_initial_state(scene), references, profile)
    result = score_states(scene, states, profile, semantics="batch", version="v1")
    agent_block = _proposal_block(result, 1, references[1])
    return {
        "format": CASE_OUTPUT_FORMAT,
        "case": scene.name,
        "source": str(source),
        "profile": profile if isinstance(profile, str) else profile.name,
        "agent": agent_block["metrics"],
        "simulated_states": agent_block["simulated_states"],
        "proposals": {"pdm_closed": _proposal_block(result, 0, references[0]), "agent": agent_block},
    }


def _numeric(value) -> bool:
    try:
        np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError):
        return False
    return True


# What parity with the official .out.json means (tests/scoring/test_parity.py): (label, tolerance, the
# `case_deltas` keys it bounds). Discrete sub-scores and flags must match exactly.
_CONTINUOUS = ("ego_progress", "score")
PARITY_TOLERANCES = (
    (
        "discrete sub-scores exact",
        0.0,
        tuple(
            f"{block}{name}"
            for block in ("", "pdm_closed_", "agent_")
            for name in V1_COLUMNS
            if name not in _CONTINUOUS
        ),
    ),
    (
        "EP, PDMS and raw progress <= 1e-9",
        1e-9,
        tuple(f"{block}{name}" for block in ("", "pdm_closed_", "agent_") for name in _CONTINUOUS)
        + ("pdm_closed_progress_raw_m", "agent_progress_raw_m"),
    ),
    ("simulated states <= 1e-4 m", 1e-4, ("states",)),
    ("flags (areas, comfort checks, event times) exact", 0.0, ("flag_mismatches",)),
)


def case_deltas(record: dict, oracle: dict) -> dict[str, float]:
    """Largest absolute differences between a `score_case` record and an official ``.out.json``: per agent
    metric, the simulated states (max over fields and steps, metres/radians) and the discrete flags."""
    deltas = {name: abs(record["agent"][name] - oracle["agent"][name]) for name in V1_COLUMNS}
    ours = np.array([record["simulated_states"][k] for k in STATE_FIELDS])
    theirs = np.array([oracle["simulated_states"][k] for k in STATE_FIELDS])
    deltas["states"] = float(np.abs(ours - theirs).max())
    mismatched_flags = 0
    for block in ("pdm_closed", "agent"):
        mine, official = record["proposals"][block], oracle["proposals"][block]
        for name in _AREA_NAMES:
            mismatched_flags += int(
                np.sum(np.array(mine["ego_areas"][name]) != np.array(official["ego_areas"][name]))
            )
        mismatched_flags += sum(
            mine["comfort_checks"][k] != official["comfort_checks"][k] for k in official["comfort_checks"]
        )
        for key in ("time_to_at_fault_collision_s", "time_to_ttc_infraction_s"):
            a, b = mine[key], official[key]
            mismatched_flags += int((a is None) != (b is None) or (a is not None and abs(a - b) > 1e-9))
        deltas[f"{block}_progress_raw_m"] = abs(mine["progress_raw_m"] - official["progress_raw_m"])
        for name in V1_COLUMNS:
            deltas[f"{block}_{name}"] = abs(mine["metrics"][name] - official["metrics"][name])
    deltas["flag_mismatches"] = float(mismatched_flags)
    return deltas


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
                    heading = float(normalize_angle(state[2]))
                    boxes[f, j] = (state[0], state[1], heading, *first_box[3:])
                    velocities[f, j] = state[3:5]
                    present[f, j] = True
        return Observations(list(order), types, boxes, velocities, present)


_AGENT_TYPE_SET = frozenset({TrackType.VEHICLE, TrackType.PEDESTRIAN, TrackType.BICYCLE, TrackType.EGO})
