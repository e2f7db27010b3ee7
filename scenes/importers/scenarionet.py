"""ScenarioNet scenario pickles (nuScenes here; Waymo, nuPlan and Argoverse 2 conversions share the
format) -> one `Log` per file, with the real self-driving car (``metadata['sdc_id']``) as the ego.

Loaded with the restricted unpickler: builtins and numpy arrays only.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from scipy.spatial import cKDTree

from navsim_lite.errors import SceneLogError
from navsim_lite.geometry.polygons import points_in_polygon, ring_area
from navsim_lite.geometry.polylines import vertex_normals
from navsim_lite.geometry.se2 import wrap_angle
from navsim_lite.planning.forecasts import UNEXPLAINED_STOPS
from navsim_lite.scene import (
    TICK_US,
    Lane,
    Log,
    LogMetadata,
    Map,
    MapLayer,
    Polygon,
    Tracks,
    TrackType,
    TrafficLights,
)
from navsim_lite.scenes.importers.convert import (
    DT,
    ImportedLog,
    WorldExtent,
    covered_tokens,
    driving_commands,
    ego_states_from_rear_axle,
    motion_from_positions,
    route_of,
    safe_log_name,
    unexplained_stops,
    vehicle_of_size,
)
from navsim_lite.scenes.importers.mapping import MapIndex, group_roadblocks, infer_intersections
from navsim_lite.scenes.importers.safe_pickle import load_pickle

LICENCE = "nuScenes (Motional) via ScenarioNet: CC BY-NC-SA 4.0 (attribution, non-commercial, share-alike)."
TRACK_TYPES = {
    "VEHICLE": TrackType.VEHICLE,
    "PEDESTRIAN": TrackType.PEDESTRIAN,
    "CYCLIST": TrackType.BICYCLE,
    "TRAFFIC_CONE": TrackType.TRAFFIC_CONE,
    "TRAFFIC_BARRIER": TrackType.BARRIER,
    "OTHER": TrackType.GENERIC_OBJECT,
    "UNSET": TrackType.GENERIC_OBJECT,
}
LANE_TYPES = ("LANE_SURFACE_STREET", "LANE_SURFACE_UNSTRUCTURE", "LANE_BIKE_LANE")
CONNECT_DISTANCE = 1.0  # m between one lane's end and the next one's start
CONNECT_HEADING = np.deg2rad(45.0)
DEFAULT_LANE_WIDTH = 3.5  # m, for connectors when no neighbouring lane gives a width


def _require(source: str, mapping, key: str, where: str):
    if not isinstance(mapping, dict) or key not in mapping:
        raise SceneLogError(source, where, f"missing key {key!r}")
    return mapping[key]


def _array(source: str, value, where: str, tail: tuple[int, ...], length: int) -> np.ndarray:
    """A per-step state array: ``length`` steps, each of shape ``tail``."""
    try:
        array = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError) as error:
        raise SceneLogError(source, where, f"is not numeric ({error})") from error
    if array.shape != (length, *tail):
        raise SceneLogError(source, where, f"has shape {array.shape}, expected {(length, *tail)}")
    return array


def _points(source: str, value, where: str) -> np.ndarray:
    """``(N, 2)`` map points from ``(N, 2)`` or ``(N, 3)`` input (the height is dropped)."""
    try:
        array = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError) as error:
        raise SceneLogError(source, where, f"is not numeric ({error})") from error
    if array.ndim != 2 or array.shape[1] not in (2, 3):
        raise SceneLogError(source, where, f"has shape {array.shape}, expected (N, 2) or (N, 3) points")
    if not np.isfinite(array).all():
        raise SceneLogError(source, where, "contains NaN or inf")
    return array[:, :2]


def import_file(path: str | Path, max_egos: int | None = None) -> list[ImportedLog]:
    """The scenario of one pickle as one log (``max_egos`` is accepted for a uniform importer API: a
    ScenarioNet file has exactly one ego, the self-driving car)."""
    path = Path(path)
    source = str(path)
    scenario = load_pickle(path)
    if not isinstance(scenario, dict):
        raise SceneLogError(source, "scenario", f"is a {type(scenario).__name__}, expected a dict")
    metadata = _require(source, scenario, "metadata", "scenario")
    tracks = _require(source, scenario, "tracks", "scenario")
    sdc_id = _require(source, metadata, "sdc_id", "metadata")
    rate = float(metadata.get("sample_rate", DT))
    if abs(rate - DT) > 1e-6:
        raise SceneLogError(
            source, "metadata.sample_rate", f"{rate} s is not supported (logs are 10 Hz: 0.1 s)"
        )
    num_steps = int(_require(source, scenario, "length", "scenario"))
    if sdc_id not in tracks:
        raise SceneLogError(source, "metadata.sdc_id", f"track {sdc_id!r} is not in tracks")
    states = {key: _track_state(source, key, value, num_steps) for key, value in tracks.items()}
    ego = states[sdc_id]
    valid_steps = np.flatnonzero(ego["valid"])
    if len(valid_steps) == 0 or len(valid_steps) != valid_steps[-1] - valid_steps[0] + 1:
        raise SceneLogError(
            source, f"tracks[{sdc_id!r}].state.valid", "the ego is not valid over one contiguous stretch"
        )
    window = slice(int(valid_steps[0]), int(valid_steps[-1]) + 1)
    scene_id = str(metadata.get("scenario_id", scenario.get("id", path.stem)))
    extent = WorldExtent(source)
    for key, state in states.items():
        extent.add(f"tracks[{key!r}].state.position", state["position"], valid=state["valid"])
    map_ = build_map(source, _require(source, scenario, "map_features", "scenario"), scene_id, extent)
    map_.validate(source)
    index = MapIndex(map_)

    # ScenarioNet's nuScenes ego box has length and width swapped (1.73 x 4.08 m for a 4.08 m Renault
    # Zoe), so the longer side is the length for every vehicle.
    length = float(np.max([ego["length"][window].max(), ego["width"][window].max()]))
    width = float(np.min([ego["length"][window].max(), ego["width"][window].max()]))
    vehicle = vehicle_of_size(length, width, float(ego["height"][window].max()) or 1.5)
    # nuScenes' ego pose is the rear axle (the ego frame's origin), so positions are rear-axle positions.
    rear = ego["position"][window]
    motion = motion_from_positions(rear, ego["heading"][window], trust_heading=True)
    ego_states = ego_states_from_rear_axle(rear, motion, vehicle)
    centres = np.stack(
        [
            rear[:, 0] + vehicle.rear_axle_to_center * np.cos(motion.heading),
            rear[:, 1] + vehicle.rear_axle_to_center * np.sin(motion.heading),
            motion.heading,
        ],
        axis=1,
    )
    matched = index.match_lanes(centres)
    route = route_of(index, centres, matched)
    others = sorted(key for key in tracks if key != sdc_id)
    log_tracks = _tracks(source, tracks, states, others, window)
    log = Log(
        name=safe_log_name(metadata.get("dataset", "scenarionet"), scene_id),
        timestamps_us=np.arange(window.start, window.stop, dtype=np.int64) * TICK_US,
        map=map_,
        ego=ego_states,
        tracks=log_tracks,
        traffic_lights=TrafficLights.empty(window.stop - window.start),
        route_roadblock_ids=route.roadblock_ids,
        driving_command=driving_commands(ego_states.poses, route),
        metadata=LogMetadata(
            source="scenarionet",
            generator=f"ScenarioNet {scenario.get('version', '')}".strip(),
            licence=LICENCE,
            extra={
                "file": path.name,
                "dataset": str(metadata.get("dataset", "")),
                "map": str(metadata.get("map", "")),
                "scenario_id": scene_id,
                # the box the scorer checks (`ScoringScene.vehicle`): the recorded ego's, not the Pacifica
                "scored_ego_box": f"recorded {vehicle.length:.2f} x {vehicle.width:.2f} m "
                "(length and width swapped back)",
                UNEXPLAINED_STOPS: unexplained_stops(ego_states, vehicle, log_tracks),
            },
        ),
        vehicle=vehicle,
    )
    log.validate(source)
    tokens, dropped = covered_tokens(log, index, matched)
    return [ImportedLog(log, tokens, dropped)]


def _track_state(source: str, key: str, track, num_steps: int) -> dict[str, np.ndarray]:
    where = f"tracks[{key!r}].state"
    state = _require(source, track, "state", f"tracks[{key!r}]")
    out = {
        "position": _array(
            source, _require(source, state, "position", where), f"{where}.position", (3,), num_steps
        ),
        "heading": _array(
            source, _require(source, state, "heading", where), f"{where}.heading", (), num_steps
        ),
        "velocity": _array(
            source, _require(source, state, "velocity", where), f"{where}.velocity", (2,), num_steps
        ),
        "valid": _array(source, _require(source, state, "valid", where), f"{where}.valid", (), num_steps) > 0,
    }
    for name in ("length", "width", "height"):
        values = np.asarray(
            state.get(name, np.full(num_steps, 1.5 if name == "height" else np.nan)), np.float64
        )
        out[name] = (
            values.reshape(num_steps, -1)[:, 0] if values.size >= num_steps else np.full(num_steps, np.nan)
        )
    out["position"] = out["position"][:, :2]
    bad = out["valid"] & ~np.isfinite(
        np.concatenate([out["position"], out["velocity"], out["heading"][:, None]], 1)
    ).all(1)
    if bad.any():
        raise SceneLogError(source, where, f"non-finite state at valid step {int(np.flatnonzero(bad)[0])}")
    return out


def _tracks(source: str, tracks: dict, states: dict, keys: list[str], window: slice) -> Tracks:
    t, n = window.stop - window.start, len(keys)
    fields = {
        name: np.zeros((t, n)) for name in ("x", "y", "heading", "vx", "vy", "length", "width", "height")
    }
    valid = np.zeros((t, n), dtype=bool)
    types = []
    for j, key in enumerate(keys):
        kind = tracks[key].get("type")
        if kind not in TRACK_TYPES:
            raise SceneLogError(
                source, f"tracks[{key!r}].type", f"{kind!r} is not one of {sorted(TRACK_TYPES)}"
            )
        types.append(int(TRACK_TYPES[kind]))
        s = states[key]
        valid[:, j] = s["valid"][window]
        size_ok = np.isfinite(s["length"][window]) & np.isfinite(s["width"][window])
        if (valid[:, j] & ~size_ok).any():
            raise SceneLogError(source, f"tracks[{key!r}].state.length", "missing box size at a valid step")
        fields["x"][:, j], fields["y"][:, j] = s["position"][window, 0], s["position"][window, 1]
        fields["heading"][:, j] = wrap_angle(s["heading"][window])
        fields["vx"][:, j], fields["vy"][:, j] = s["velocity"][window, 0], s["velocity"][window, 1]
        long_side = np.maximum(s["length"][window], s["width"][window])
        short_side = np.minimum(s["length"][window], s["width"][window])
        vehicle = TRACK_TYPES[kind] == TrackType.VEHICLE
        fields["length"][:, j] = long_side if vehicle else s["length"][window]
        fields["width"][:, j] = short_side if vehicle else s["width"][window]
        fields["height"][:, j] = s["height"][window]
        for name in fields:
            fields[name][~valid[:, j], j] = 0.0
    return Tracks(
        tokens=np.array(keys, dtype=str), types=np.array(types, dtype=np.int8), valid=valid, **fields
    )


def build_map(source: str, features: dict, name: str, extent: WorldExtent) -> Map:
    """nuScenes lanes (with polygons) become LANEs; lane connectors (ScenarioNet stores their
    centrelines only) become LANE_CONNECTORs with a polygon of the neighbouring lanes' width; the lane
    graph comes from matching end points; junctions are the hulls of touching connectors. The map's
    points join ``extent`` (the scenario's tracks already in it), checked before anything is built."""
    centrelines, polygons = {}, {}
    for key, feature in features.items():
        if not isinstance(feature, dict) or feature.get("type") not in LANE_TYPES:
            continue
        line = _points(
            source,
            _require(source, feature, "polyline", f"map_features[{key!r}]"),
            f"map_features[{key!r}].polyline",
        )
        extent.add(f"map_features[{key!r}].polyline", line)
        keep = np.concatenate([[True], np.linalg.norm(np.diff(line, axis=0), axis=1) > 1e-3])
        line = line[keep]
        if len(line) < 2:
            continue
        centrelines[str(key)] = line
        if "polygon" in feature:
            ring = _points(source, feature["polygon"], f"map_features[{key!r}].polygon")
            extent.add(f"map_features[{key!r}].polygon", ring)
            if len(ring) >= 3:
                polygons[str(key)] = ring
    if not centrelines:
        raise SceneLogError(source, "map_features", "no lanes (no map to score against)")
    extent.check()
    widths = {k: ring_area(r) / max(_length(centrelines[k]), 1e-6) for k, r in polygons.items()}
    successors, predecessors = _connect(centrelines)
    lanes = {}
    for key, line in centrelines.items():
        near = [widths[k] for k in (*successors[key], *predecessors[key]) if k in widths]
        width = widths.get(key) or (float(np.median(near)) if near else DEFAULT_LANE_WIDTH)
        width = float(np.clip(width, 2.0, 6.0))
        normals = vertex_normals(line)
        left, right = line + normals * width / 2, line - normals * width / 2
        is_lane = key in polygons
        lanes[key] = Lane(
            id=key,
            layer=MapLayer.LANE if is_lane else MapLayer.LANE_CONNECTOR,
            roadblock_id="",
            centerline=line,
            left_boundary=left,
            right_boundary=right,
            polygon=Polygon(polygons[key]) if is_lane else Polygon(np.concatenate([left, right[::-1]])),
            successors=tuple(sorted(successors[key])),
            predecessors=tuple(sorted(predecessors[key])),
        )
    roadblocks = group_roadblocks(lanes)
    connectors = [k for k, lane in lanes.items() if lane.layer == MapLayer.LANE_CONNECTOR]
    areas = infer_intersections(lanes, candidates=connectors, whole_lanes=True)
    for rb in roadblocks:
        if rb.layer != MapLayer.ROADBLOCK_CONNECTOR:
            continue
        middle = np.array([lanes[rb.lane_ids[0]].centerline[len(lanes[rb.lane_ids[0]].centerline) // 2]])
        rb.intersection_id = next((a.id for a in areas if points_in_polygon(middle, a.polygon)[0]), None)
    return Map.build(name, lanes.values(), roadblocks, areas)


def _length(line: np.ndarray) -> float:
    return float(np.linalg.norm(np.diff(line, axis=0), axis=1).sum())


def _connect(centrelines: dict[str, np.ndarray]) -> tuple[dict[str, set], dict[str, set]]:
    """Successor links between lanes whose end and start points meet, heading on."""
    keys = sorted(centrelines)
    starts = np.array([centrelines[k][0] for k in keys])
    start_heading = np.array([np.arctan2(*(centrelines[k][1] - centrelines[k][0])[::-1]) for k in keys])
    tree = cKDTree(starts)
    successors = {k: set() for k in keys}
    predecessors = {k: set() for k in keys}
    for key in keys:
        line = centrelines[key]
        end_heading = np.arctan2(*(line[-1] - line[-2])[::-1])
        for j in tree.query_ball_point(line[-1], CONNECT_DISTANCE):
            other = keys[j]
            if other != key and abs(float(wrap_angle(start_heading[j] - end_heading))) < CONNECT_HEADING:
                successors[key].add(other)
                predecessors[other].add(key)
    return successors, predecessors
