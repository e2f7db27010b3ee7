"""What the metric cache holds per token (pdm-score.md §2): the logged objects over 0-5 s at 10 Hz,
the map crop, route lanes and centreline, as the scorer's `ScoringScene`; and the content digest
that keys it."""

from __future__ import annotations

import hashlib

import numpy as np

from navsim_lite.geometry.polylines import Path
from navsim_lite.planning.forecasts import UNEXPLAINED_STOPS, ObjectFrames
from navsim_lite.planning.route import Route, scene_route
from navsim_lite.scene.ego import EGO_FIELDS
from navsim_lite.scene.map import Map
from navsim_lite.scene.scene import Scene
from navsim_lite.scene.tracks import TRACK_FIELDS, TrackType
from navsim_lite.scoring.scoring_scene import build_scoring_scene

HORIZON_STEPS = 50  # 0..5 s at 0.1 s: 51 frames


def ground_truth_objects(scene: Scene, num_steps: int = HORIZON_STEPS) -> ObjectFrames:
    """Logged objects over ``num_steps + 1`` ticks from the current frame. Our logs are 10 Hz, so no
    interpolation is needed (NAVSIM interpolates its 2 Hz annotations). Objects never present in the
    horizon and EGO-type tracks are dropped; absent entries are zero with ``present`` False."""
    i = scene.current_index
    ticks = slice(i, min(i + num_steps + 1, scene.tracks.num_ticks))
    tracks = scene.tracks
    valid = tracks.valid[ticks]
    keep = np.flatnonzero(valid.any(axis=0) & (tracks.types != int(TrackType.EGO)))
    present = valid[:, keep]
    columns = {name: np.where(present, getattr(tracks, name)[ticks][:, keep], 0.0) for name in TRACK_FIELDS}
    boxes = np.stack([columns[k] for k in ("x", "y", "heading", "length", "width", "height")], axis=-1)
    return ObjectFrames(
        tokens=tracks.tokens[keep].copy(),
        types=tracks.types[keep].copy(),
        boxes=boxes,
        velocities=np.stack([columns["vx"], columns["vy"]], axis=-1),
        present=present.copy(),
    )


def scoring_scene_from_scene(scene: Scene, planned_route: tuple[Route, Path] | None = None):
    """The scorer's `ScoringScene` of ``scene`` with its logged future objects; route lanes and
    centreline are PDM-Closed's (pdm-score.md §2.2), passed as ``planned_route`` (corrected route,
    centreline) where the caller has them from `scene_route` already. It also carries what only EPDMS
    reads: the on-route red lane connectors per 10 Hz step (TLC) and the logged ego past (HC)."""
    from navsim_lite.scoring.scoring_scene import HumanHistory

    if planned_route is None:
        route, _, line = scene_route(scene)
    else:
        route, line = planned_route
    scoring_scene = build_scoring_scene(scene, route.lane_ids, line.poses, ground_truth_objects(scene))
    scoring_scene.red_light_lane_ids = red_light_lane_ids(scene, route.lane_ids)
    scoring_scene.human_history = HumanHistory(human_history_states(scene))
    return scoring_scene


def red_light_lane_ids(
    scene: Scene, route_lane_ids: tuple[str, ...], num_steps: int = HORIZON_STEPS
) -> list[frozenset[str]]:
    """Per step 0..``num_steps`` from the current frame, the on-route lane connectors whose light is RED
    (pdm-score.md §2.3, v2: NAVSIM adds them as ``red_light_<id>`` polygons)."""
    from navsim_lite.scene.ego import TrafficLightStatus
    from navsim_lite.scene.map import MapLayer

    lights = scene.traffic_lights
    signalled = [
        (lane.id, lane.traffic_light_id)
        for lane in (scene.map.lanes[i] for i in route_lane_ids)
        if lane.layer == MapLayer.LANE_CONNECTOR and lane.traffic_light_id is not None
    ]
    last = min(scene.current_index + num_steps, len(lights.states) - 1)
    return [
        frozenset(lane for lane, light in signalled if lights.status(tick, light) == TrafficLightStatus.RED)
        for tick in range(scene.current_index, last + 1)
    ]


def human_history_states(scene: Scene) -> np.ndarray:
    """NAVSIM v2's logged past for HC (pdm-score.md §3.7): the 2 Hz history frames (-1.5 .. 0 s)
    interpolated linearly at ``arange(-1.5, 0, 0.1)[:-1]`` (-1.5 .. -0.2 s, 14 states of 11 entries).
    Steering rate and yaw acceleration are not logged and stay 0."""
    from navsim_lite.scene.log import FRAME_STRIDE, HISTORY_TICKS
    from navsim_lite.simulation.state import NUM_STATES, StateIndex

    frames = np.arange(scene.current_index - HISTORY_TICKS, scene.current_index + 1, FRAME_STRIDE)
    if frames[0] < 0:
        return np.zeros((0, NUM_STATES))
    ego = scene.ego
    frame_times = (scene.timestamps_us[frames] - scene.timestamps_us[scene.current_index]) * 1e-6
    times = np.arange(frame_times[0], frame_times[-1], 0.1)[:-1]
    fields = {
        StateIndex.X: ego.x,
        StateIndex.Y: ego.y,
        StateIndex.HEADING: np.unwrap(ego.heading[frames]),
        StateIndex.VELOCITY_X: ego.vx,
        StateIndex.VELOCITY_Y: ego.vy,
        StateIndex.ACCELERATION_X: ego.ax,
        StateIndex.ACCELERATION_Y: ego.ay,
        StateIndex.STEERING_ANGLE: ego.steering,
        StateIndex.ANGULAR_VELOCITY: ego.yaw_rate,
    }
    states = np.zeros((len(times), NUM_STATES))
    for index, values in fields.items():
        at_frames = values if index == StateIndex.HEADING else values[frames]
        states[:, index] = np.interp(times, frame_times, at_frames)
    return states


def _update(digest, *arrays) -> None:
    for array in arrays:
        array = np.ascontiguousarray(array)
        digest.update(str(array.dtype).encode())
        digest.update(str(array.shape).encode())
        digest.update(array.tobytes())


_MAP_DIGESTS: dict[int, tuple[Map, str]] = {}


def map_digest(map_: Map) -> str:
    """Digest of a map's geometry, graph and attributes (memoised per map object: a log's tokens share it)."""
    cached = _MAP_DIGESTS.get(id(map_))
    if cached is not None and cached[0] is map_:
        return cached[1]
    digest = hashlib.blake2b(digest_size=16)
    digest.update(map_.name.encode())
    for lane in sorted(map_.lanes.values(), key=lambda lane: lane.id):
        digest.update(
            repr((lane.id, lane.layer.value, lane.roadblock_id, lane.successors, lane.predecessors)).encode()
        )
        digest.update(
            repr((lane.speed_limit, lane.left_neighbor, lane.right_neighbor, lane.traffic_light_id)).encode()
        )
        _update(digest, lane.centerline, *lane.polygon.rings)
    for rb in sorted(map_.roadblocks.values(), key=lambda rb: rb.id):
        digest.update(repr((rb.id, rb.layer.value, rb.lane_ids, rb.successors, rb.predecessors)).encode())
        _update(digest, *rb.polygon.rings)
    for area in sorted(map_.areas.values(), key=lambda area: area.id):
        digest.update(repr((area.id, area.layer.value)).encode())
        _update(digest, *area.polygon.rings)
    value = digest.hexdigest()
    _MAP_DIGESTS[id(map_)] = (map_, value)
    return value


def scene_digest(scene: Scene) -> str:
    """Digest of everything in a `Scene` the cache entry depends on."""
    digest = hashlib.blake2b(digest_size=16)
    digest.update(
        repr((scene.token, scene.current_tick, scene.window_start, scene.route_roadblock_ids)).encode()
    )
    digest.update(repr(scene.vehicle).encode())
    digest.update(map_digest(scene.map).encode())
    _update(digest, scene.timestamps_us, *(getattr(scene.ego, name) for name in EGO_FIELDS))
    _update(digest, scene.tracks.tokens, scene.tracks.types, scene.tracks.valid)
    _update(digest, *(getattr(scene.tracks, name) for name in TRACK_FIELDS))
    _update(digest, scene.traffic_lights.ids, scene.traffic_lights.states, scene.driving_command)
    digest.update(repr(scene.metadata.extra.get(UNEXPLAINED_STOPS)).encode())  # PDM-Closed stops at them
    return digest.hexdigest()
