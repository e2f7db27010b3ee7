"""The scene side of scoring: one or more `ScoringScene`s packed into arrays, once per scene.

Everything here depends on the scenes only, never on the proposals, so it is computed once per scene and
cached on it (`scene_pack`); a batch of scenes joins their objects' summaries (the rest of an object is
made where a search reaches it), keeps each scene's polygons and centreline as they are (queried scene by
scene) and concatenates their layer masks (`ScenePack.build`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from functools import cached_property

import numpy as np
from numba import njit

from navsim_lite.errors import InputError
from navsim_lite.geometry.boxes import CONTACT_CHUNK, LazyObjects
from navsim_lite.geometry.polygons import PackedPolygons, SceneByScenePolygons, pad_concatenate
from navsim_lite.geometry.polylines import PackedPolylines, SceneByScenePolylines
from navsim_lite.metrics.nc import STOPPED_TRACK_SPEED
from navsim_lite.scene.map import DRIVABLE_LAYERS, LANE_LAYERS, FlatPolygons, MapLayer
from navsim_lite.scene.tracks import AGENT_TYPES, TrackType
from navsim_lite.scoring.scoring_scene import ScoringScene

RED_LIGHT_TOKEN = "red_light"  # NAVSIM skips any observation whose token contains this
# whether each track type is an agent, then False for any other value (a lookup: np.isin costs ~20 us)
_IS_AGENT_TYPE = np.isin(np.arange(len(TrackType) + 1), [int(t) for t in AGENT_TYPES])


# The polygon layer masks, in the order `PackedPolygons.area_flags` and its grid read them.
MAP_MASKS = ("is_lane", "is_drivable", "is_on_route", "is_intersection")


@dataclass(eq=False)
class ScenePack:
    """One or more scenes packed for one vectorised pass over the proposals of all of them (S scenes, F
    frames, K polygons); rows only ever meet their own scene's objects, polygons and centreline.

    Objects are ragged: all scenes' objects numbered in one sequence (O objects in all), scene s holding
    ``object_start[s]:object_start[s + 1]``, so that a batch of scenes pads nothing (padding every scene to
    the largest, a nuScenes crop of 180 objects beside synthetic ones of 20, was most of a batch's cost);
    per object only a summary is taken up front (`object_summaries`), the rest where a search reaches it.
    Object-level results are ``(R, max_objects)`` per row, indexed by the object's place in its scene."""

    scenes: list[ScoringScene]
    # what the searches read of the objects (centres, radii, usable frames, corners), each object's and
    # pair's made where a search first reads it
    objects: LazyObjects
    usable: np.ndarray  # (O, F) present and not a red-light token
    centre_extents: np.ndarray  # (O, 5) `boxes.centre_extents`, which the searches prune with
    is_agent: np.ndarray  # (O,)
    stopped: np.ndarray  # (O,) static type, or an agent stopped at its first sighting
    types: np.ndarray  # (O,)
    object_start: np.ndarray  # (S + 1,) scene s's objects are object_start[s]:object_start[s + 1]
    tokens: list[np.ndarray]
    polygons: PackedPolygons | SceneByScenePolygons  # one scene | several, queried scene by scene
    is_lane: np.ndarray  # (S, K)
    is_drivable: np.ndarray
    is_on_route: np.ndarray
    is_intersection: np.ndarray
    centerlines: PackedPolylines | SceneByScenePolylines  # the same
    num_frames: int
    _contact_extents: dict = field(default_factory=dict, repr=False)  # see `contact_extents`

    @property
    def num_objects(self) -> int:
        """O, the objects of all scenes."""
        return int(self.object_start[-1])

    @cached_property
    def max_objects(self) -> int:
        """The most objects of one scene (at least 1): the width of per-row object results."""
        return max(int(np.diff(self.object_start).max()), 1)

    def contact_extents(
        self, ego_radius: float, num_steps: int, frame_offsets: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """The store of `boxes.contact_extents` of the objects ``(O, C, D, 4)`` and which of them are known
        ``(O,)``, which `first_box_contacts` fills where a row needs them (most objects of a crop are far
        from every row), kept per (ego radius, steps, frame offsets): NC and TTC of a scene scored again
        reuse them."""
        key = (ego_radius, num_steps, frame_offsets.tobytes())
        cached = self._contact_extents.get(key)
        if cached is None:
            num_chunks = (num_steps + CONTACT_CHUNK - 1) // CONTACT_CHUNK
            cached = self._contact_extents[key] = (
                np.empty((self.num_objects, num_chunks, len(frame_offsets), 4)),
                np.zeros(self.num_objects, dtype=bool),
            )
        return cached

    @cached_property
    def layer_masks(self) -> np.ndarray:
        """``(4, S, K)`` the `MAP_MASKS` stacked, as `PackedPolygons.area_flags` takes them."""
        return np.stack([getattr(self, name) for name in MAP_MASKS])

    def object_index(self, scene: np.ndarray, obj: np.ndarray) -> np.ndarray:
        """The flat object index of object ``obj`` (its place in its scene) of scene ``scene``."""
        return self.object_start[scene] + obj

    @classmethod
    def build(cls, scenes: list[ScoringScene]) -> ScenePack:
        """The pack of ``scenes``: their objects' summaries joined (nothing padded, no box copied), their
        maps from each scene's cached map part where it has one (`_map`)."""
        frames = sorted({scene.observations.num_frames for scene in scenes})
        if len(frames) != 1:
            raise InputError(f"scenes scored together need the same number of frames, got {frames}")
        if len(scenes) == 1:
            return cls(**cls._objects(scenes), **cls._map(scenes[0]))
        maps = [cls._map(scene) for scene in scenes]
        polygon_masks = {name: pad_concatenate([m[name] for m in maps], False) for name in MAP_MASKS}
        return cls(
            **cls._objects(scenes),
            polygons=SceneByScenePolygons([m["polygons"] for m in maps]),
            centerlines=SceneByScenePolylines([m["centerlines"] for m in maps]),
            **polygon_masks,
        )

    @staticmethod
    def _objects(scenes: list[ScoringScene]) -> dict:
        """The object arrays of ``scenes``, numbered in one sequence: each scene's summary
        (`object_summaries`), the rest made where a search reaches it (`LazyObjects`)."""
        observations = [scene.observations for scene in scenes]
        summaries = [object_summaries(scene) for scene in scenes]
        joined = {name: _joined([summary[name] for summary in summaries]) for name in OBJECT_SUMMARY}
        # the scene's own boxes (a changed scene needs a new pack, as for every other array here)
        objects = LazyObjects([obs.boxes for obs in observations], joined["usable"])
        return {
            "scenes": list(scenes),
            "objects": objects,
            **joined,
            "types": _joined([obs.types for obs in observations]),
            "object_start": objects.object_start,
            "tokens": [obs.tokens for obs in observations],
            "num_frames": observations[0].num_frames,
        }

    @staticmethod
    def _map(scene: ScoringScene) -> dict:
        """The map arrays of one scene: its polygons, their layer masks ``(1, K)`` and its centreline; cached
        on the scene (`attach_structures` puts a metric-cache entry's there)."""
        cached = getattr(scene, "_scoring_map", None)
        if cached is None:
            cached = scene._scoring_map = ScenePack._build_map(scene)
        return dict(cached)

    @staticmethod
    def _build_map(scene: ScoringScene) -> dict:
        layers = scene.map.layers
        is_lane = np.isin(layers, [layer.value for layer in LANE_LAYERS])
        masks = np.zeros((4, 1, max(len(scene.map), 1)), dtype=bool)
        masks[:, 0, : len(scene.map)] = (
            is_lane,
            np.isin(layers, [layer.value for layer in DRIVABLE_LAYERS]),
            is_lane & np.isin(scene.map.ids, list(scene.route_lane_ids)),
            layers == MapLayer.INTERSECTION.value,
        )
        return {
            "polygons": PackedPolygons([scene.map.polygons]),
            "is_lane": masks[0],
            "is_drivable": masks[1],
            "is_on_route": masks[2],
            "is_intersection": masks[3],
            "centerlines": PackedPolylines([scene.centerline[:, :2]]),
        }


OBJECT_SUMMARY = ("usable", "centre_extents", "is_agent", "stopped")  # `object_summaries`' arrays, by name


def _joined(parts: list[np.ndarray]) -> np.ndarray:
    """``parts`` concatenated; the only part itself (a scene scored alone copies nothing)."""
    return parts[0] if len(parts) == 1 else np.concatenate(parts)


def object_summaries(scene: ScoringScene) -> dict[str, np.ndarray]:
    """What a pack takes up front of the scene's N objects: the frames where the metrics see each
    (present and not a red-light token) object-major ``(N, F)``, its `boxes.centre_extents` ``(N, 5)``,
    whether it is an agent ``(N,)`` (of `AGENT_TYPES`; any other value is not) and whether it counts as
    stopped ``(N,)`` (not an agent, or an agent no faster than `STOPPED_TRACK_SPEED` at its first
    sighting, as `Observations.first_speed` gives it); cached on the scene (`attach_structures` puts a
    metric-cache entry's there)."""
    cached = getattr(scene, "_scoring_objects", None)
    if cached is None:
        obs = scene.observations
        count = len(obs.tokens)
        usable, extents = np.empty((count, obs.num_frames), dtype=bool), np.empty((count, 5))
        first_speed = np.empty(count)
        red_light = np.char.find(obs.tokens, RED_LIGHT_TOKEN) >= 0
        _summarise_objects(obs.boxes, obs.present, obs.velocities, red_light, usable, extents, first_speed)
        types = obs.types
        is_agent = _IS_AGENT_TYPE[np.where((types >= 0) & (types < len(TrackType)), types, len(TrackType))]
        stopped = ~is_agent | (first_speed <= STOPPED_TRACK_SPEED)
        cached = {"usable": usable, "centre_extents": extents, "is_agent": is_agent, "stopped": stopped}
        scene._scoring_objects = cached
    return cached


@njit(cache=True)
def _summarise_objects(frame_boxes, present, velocities, red_light, usable, extents, first_speed):
    """The arrays of `object_summaries` from boxes ``(F, N, 6)``, ``present (F, N)``, ``velocities (F, N,
    2)`` and ``red_light (N,)``, in one pass: ``usable (N, F)``; ``extents (N, 5)``, the box of its usable
    centres and its largest half diagonal there (libm's hypot, which numpy's calls too; taken again only
    where the size changes, which is rare); ``first_speed (N,)``, at its first sighting (frame 0's where it
    is never present)."""
    for n in range(frame_boxes.shape[1]):
        length = width = half_diagonal = np.nan
        first = -1
        low_x = low_y = np.inf
        high_x = high_y = -np.inf
        widest = 0.0
        for f in range(frame_boxes.shape[0]):
            usable[n, f] = present[f, n] and not red_light[n]
            if first < 0 and present[f, n]:
                first = f
            if not usable[n, f]:
                continue
            if frame_boxes[f, n, 3] != length or frame_boxes[f, n, 4] != width:
                length, width = frame_boxes[f, n, 3], frame_boxes[f, n, 4]
                half_diagonal = math.hypot(length, width) / 2.0
            x, y = frame_boxes[f, n, 0], frame_boxes[f, n, 1]
            low_x, high_x, low_y, high_y = min(low_x, x), max(high_x, x), min(low_y, y), max(high_y, y)
            widest = max(widest, half_diagonal)
        extents[n, 0], extents[n, 1], extents[n, 2] = low_x, low_y, high_x
        extents[n, 3], extents[n, 4] = high_y, widest
        first = max(first, 0)
        first_speed[n] = math.hypot(velocities[first, n, 0], velocities[first, n, 1])


def pack_structures(scene: ScoringScene) -> dict[str, np.ndarray]:
    """The scene-only part of the scene's pack as named arrays: the map's (its polygons' bands, bounds and
    the grid that `area_flags` reads, the layer masks, the centreline chunks) and the objects' summaries
    (`object_summaries`: F + 7 values an object): what a metric-cache entry stores so that scoring the scene
    the first time does not rebuild them. The rest of the object arrays is made where a search reaches
    an object (`LazyObjects`), from the boxes the entry holds anyway."""
    parts = ScenePack._map(scene)
    parts["polygons"].grid(np.stack([parts[name] for name in MAP_MASKS]))
    out = {name: parts[name] for name in MAP_MASKS}
    out.update({f"polygons.{name}": value for name, value in parts["polygons"].arrays().items()})
    out.update({f"centerlines.{name}": value for name, value in parts["centerlines"].arrays().items()})
    out.update({f"objects.{name}": value for name, value in object_summaries(scene).items()})
    return out


def attach_structures(scene: ScoringScene, arrays: dict[str, np.ndarray]) -> None:
    """Make ``arrays`` (`pack_structures` of this scene's content) the scene's cached map part and object
    summaries."""
    parts: dict[str, dict[str, np.ndarray]] = {"polygons": {}, "centerlines": {}, "objects": {}}
    for name, value in arrays.items():
        part, _, rest = name.partition(".")
        if rest:
            parts[part][rest] = value
    rings = FlatPolygons.of(scene.map.polygons)  # a loaded entry's: its flat arrays, nothing built
    scene._scoring_map = {
        **{name: arrays[name] for name in MAP_MASKS},
        "polygons": PackedPolygons.from_arrays(parts["polygons"], rings.vertices, rings.ring_sizes),
        "centerlines": PackedPolylines.from_arrays(parts["centerlines"]),
    }
    scene._scoring_objects = {name: parts["objects"][name] for name in OBJECT_SUMMARY}


def scene_pack(scene: ScoringScene) -> ScenePack:
    """The pack of a single scene, cached on it (rasters and geometry are reused across calls): the
    per-scene precomputation, done once however often the scene is scored."""
    pack = getattr(scene, "_scoring_pack", None)
    if pack is None:
        pack = ScenePack.build([scene])
        scene._scoring_pack = pack
    return pack
