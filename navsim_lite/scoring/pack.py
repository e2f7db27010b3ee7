"""The scene side of scoring: one or more `ScoringScene`s packed into padded arrays, once per scene.

Everything here depends on the scenes only, never on the proposals, so it is computed once per scene and
cached on it (`scene_pack`); batches of scenes concatenate their packs.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from navsim_lite.errors import InputError
from navsim_lite.geometry.boxes import box_corners, polygon_centroid
from navsim_lite.geometry.polygons import PackedPolygons, pad_concatenate
from navsim_lite.geometry.polylines import PackedPolylines
from navsim_lite.metrics.nc import STOPPED_TRACK_SPEED
from navsim_lite.scene.map import DRIVABLE_LAYERS, LANE_LAYERS, MapLayer
from navsim_lite.scene.tracks import AGENT_TYPES
from navsim_lite.scoring.scoring_scene import ScoringScene

RED_LIGHT_TOKEN = "red_light"  # NAVSIM skips any observation whose token contains this


@dataclass(eq=False)
class ScenePack:
    """One or more scenes packed into padded arrays (S scenes, F frames, N objects, K polygons), so that the
    proposals of all of them are checked in one vectorised pass; rows only ever meet their own scene's
    objects, polygons and centreline."""

    scenes: list[ScoringScene]
    corners: np.ndarray  # (S, F, N, 4, 2) object corners
    centroids: np.ndarray  # (S, F, N, 2) GEOS centroids of the object polygons
    centres: np.ndarray  # (S, F, N, 2)
    radius: np.ndarray  # (S, F, N) bounding-circle radius
    usable: np.ndarray  # (S, F, N) present, not padding, not a red-light token
    is_agent: np.ndarray  # (S, N)
    stopped: np.ndarray  # (S, N) static type, or an agent stopped at its first sighting
    types: np.ndarray  # (S, N)
    tokens: list[np.ndarray]
    polygons: PackedPolygons
    is_lane: np.ndarray  # (S, K)
    is_drivable: np.ndarray
    is_on_route: np.ndarray
    is_intersection: np.ndarray
    centerlines: PackedPolylines

    @property
    def num_frames(self) -> int:
        return self.corners.shape[1]

    @classmethod
    def build(cls, scenes: list[ScoringScene]) -> ScenePack:
        frames = {scene.observations.num_frames for scene in scenes}
        if len(frames) != 1:
            raise InputError(f"scenes scored together need the same number of frames, got {sorted(frames)}")
        (num_frames,) = frames
        num_objects = max([len(scene.observations.tokens) for scene in scenes] + [1])
        num_scenes = len(scenes)
        boxes = np.zeros((num_scenes, num_frames, num_objects, 6))
        boxes[..., 3:5] = 1.0  # padding boxes: never usable, but keep the geometry finite
        usable = np.zeros((num_scenes, num_frames, num_objects), dtype=bool)
        is_agent = np.zeros((num_scenes, num_objects), dtype=bool)
        stopped = np.ones((num_scenes, num_objects), dtype=bool)
        types = np.zeros((num_scenes, num_objects), dtype=np.int64)
        agent_types = [int(t) for t in AGENT_TYPES]
        for s, scene in enumerate(scenes):
            obs = scene.observations
            n = len(obs.tokens)
            red_light = np.array([RED_LIGHT_TOKEN in token for token in obs.tokens], dtype=bool)
            boxes[s, :, :n] = obs.boxes
            usable[s, :, :n] = obs.present & ~red_light[None, :]
            is_agent[s, :n] = np.isin(obs.types, agent_types)
            stopped[s, :n] = ~is_agent[s, :n] | (obs.first_speed() <= STOPPED_TRACK_SPEED)
            types[s, :n] = obs.types
        corners = box_corners(boxes[..., :2], boxes[..., 2], boxes[..., 3] / 2.0, boxes[..., 4] / 2.0)
        with np.errstate(divide="ignore", invalid="ignore"):
            centroids = polygon_centroid(corners)
        num_polygons = max([len(scene.map) for scene in scenes] + [1])
        masks = np.zeros((4, num_scenes, num_polygons), dtype=bool)
        for s, scene in enumerate(scenes):
            k = len(scene.map)
            layers = scene.map.layers
            masks[0, s, :k] = np.isin(layers, [layer.value for layer in LANE_LAYERS])
            masks[1, s, :k] = np.isin(layers, [layer.value for layer in DRIVABLE_LAYERS])
            masks[2, s, :k] = masks[0, s, :k] & np.isin(scene.map.ids, list(scene.route_lane_ids))
            masks[3, s, :k] = layers == MapLayer.INTERSECTION.value
        return cls(
            scenes=list(scenes),
            corners=corners,
            centroids=centroids,
            centres=boxes[..., :2],
            radius=np.hypot(boxes[..., 3], boxes[..., 4]) / 2.0,
            usable=usable,
            is_agent=is_agent,
            stopped=stopped,
            types=types,
            tokens=[scene.observations.tokens for scene in scenes],
            polygons=PackedPolygons([scene.map.polygons for scene in scenes]),
            is_lane=masks[0],
            is_drivable=masks[1],
            is_on_route=masks[2],
            is_intersection=masks[3],
            centerlines=PackedPolylines([scene.centerline[:, :2] for scene in scenes]),
        )

    @classmethod
    def concatenate(cls, packs: list[ScenePack]) -> ScenePack:
        """One pack of all scenes of ``packs`` (objects and polygons padded to the largest scene)."""
        if len({p.num_frames for p in packs}) != 1:
            raise InputError("scenes scored together need the same number of observation frames")
        arrays = {}
        for name, fill in (("corners", 0.0), ("centroids", 0.0), ("centres", 0.0), ("radius", 0.0),
                           ("usable", False), ("is_agent", False), ("stopped", True), ("types", 0),
                           ("is_lane", False), ("is_drivable", False), ("is_on_route", False),
                           ("is_intersection", False)):  # fmt: skip
            # (S, F, N, ...) or (S, N) / (S, K): only the object or polygon axis differs between packs
            arrays[name] = pad_concatenate([getattr(p, name) for p in packs], fill)
        return cls(
            scenes=[scene for p in packs for scene in p.scenes],
            tokens=[tokens for p in packs for tokens in p.tokens],
            polygons=PackedPolygons.concatenate([p.polygons for p in packs]),
            centerlines=PackedPolylines.concatenate([p.centerlines for p in packs]),
            **arrays,
        )


def scene_pack(scene: ScoringScene) -> ScenePack:
    """The pack of a single scene, cached on it (rasters and geometry are reused across calls): the
    per-scene precomputation, done once however often the scene is scored."""
    pack = getattr(scene, "_scoring_pack", None)
    if pack is None:
        pack = ScenePack.build([scene])
        scene._scoring_pack = pack
    return pack
