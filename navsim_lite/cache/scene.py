"""What the metric cache holds per token (pdm-score.md §2): the logged objects over 0-5 s at 10 Hz,
the map crop, route lanes and centreline, as the scorer's `ScoringScene`; and the content digest
that keys it."""

from __future__ import annotations

import hashlib

import numpy as np

from navsim_lite.planning.forecasts import ObjectFrames
from navsim_lite.planning.route import scene_route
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


def scoring_scene_from_scene(scene: Scene):
    """The scorer's `ScoringScene` of ``scene`` with its logged future objects; route lanes and
    centreline are PDM-Closed's (pdm-score.md §2.2)."""
    route, _, line = scene_route(scene)
    return build_scoring_scene(scene, route.lane_ids, line.poses, ground_truth_objects(scene))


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
    return digest.hexdigest()
