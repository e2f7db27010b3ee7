"""Score simulated plans against one scene: the glue between `navsim_lite.simulation` and
`navsim_lite.metrics` (pdm-score.md §3).

`score_plans` scores agent plans the way NAVSIM scores its agent output: each plan with the PDM-Closed
reference as row 0 ("candidate" semantics, EP normalised against the reference only), while simulating and
checking all plans in one vectorised pass; ``semantics="batch"`` normalises EP over all proposals, which is
what PDM-Closed does with its own proposals (`score_states`).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from navsim_lite.errors import InputError
from navsim_lite.geometry.boxes import (
    CORNER_NAMES,
    FRONT_LEFT,
    FRONT_RIGHT,
    box_corners,
    boxes_touch_polygon,
    circles_touch,
    ego_coords,
    polygon_centroid,
    rectangles_overlap,
    segment_overlaps_convex,
)
from navsim_lite.geometry.polygons import PackedPolygons, pad_concatenate
from navsim_lite.geometry.polylines import PackedPolylines
from navsim_lite.geometry.se2 import relative_angle
from navsim_lite.metrics import comfort as comfort_metric
from navsim_lite.metrics import ddc as ddc_metric
from navsim_lite.metrics import ec as ec_metric
from navsim_lite.metrics import ep as ep_metric
from navsim_lite.metrics import hc as hc_metric
from navsim_lite.metrics import lk as lk_metric
from navsim_lite.metrics import nc as nc_metric
from navsim_lite.metrics import tlc as tlc_metric
from navsim_lite.metrics import ttc as ttc_metric
from navsim_lite.metrics.dac import drivable_area_compliance
from navsim_lite.metrics.ego_area import (
    DRIVABLE_LAYERS,
    LANE_LAYERS,
    MULTIPLE_LANES,
    NON_DRIVABLE_AREA,
    ego_area_flags,
    outside_corners,
)
from navsim_lite.metrics.epdms import COLUMNS as EPDMS_COLUMNS
from navsim_lite.metrics.epdms import epdms as epdms_score
from navsim_lite.metrics.epdms import human_penalty_filter
from navsim_lite.metrics.pdms import pdm_score
from navsim_lite.metrics.scene import ScoringScene
from navsim_lite.scene.map import MapLayer
from navsim_lite.scene.tracks import AGENT_TYPES, TrackType
from navsim_lite.scene.vehicle import PACIFICA, VehicleParameters
from navsim_lite.simulation import (
    NUM_REFERENCE_POSES,
    REFERENCE_INTERVAL_S,
    global_poses_to_reference,
    initial_state_array,
    plan_to_reference,
    simulate,
    validate_plans,
)
from navsim_lite.simulation.state import NUM_STATES, StateIndex

RED_LIGHT_TOKEN = "red_light"  # NAVSIM skips any observation whose token contains this
V2_TTC_LAST_STEP = 31  # v2 caches 41 frames, so TTC checks ego steps 0..31 only
V1_COLUMNS = (
    "no_at_fault_collisions",
    "drivable_area_compliance",
    "ego_progress",
    "time_to_collision_within_bound",
    "comfort",
    "driving_direction_compliance",
    "score",
)
V2_COLUMNS = (*EPDMS_COLUMNS, "score")


@dataclass(frozen=True)
class Explanation:
    """Why a term is below 1: the metric, when (step and seconds), what (object token and type, collision
    type), or which ego corners left the drivable area, plus a one-line message."""

    metric: str
    step: int | None
    time_s: float | None
    message: str
    token: str | None = None
    object_type: str | None = None
    collision_type: str | None = None
    corners: tuple[str, ...] = ()

    def as_dict(self) -> dict:
        return {
            k: (list(v) if isinstance(v, tuple) else v)
            for k, v in self.__dict__.items()
            if v not in (None, ())
        }


@dataclass(eq=False)
class ScoreResult:
    """Per-proposal scores ``(P,)``, simulated states ``(P, 41, 11)`` and explanations."""

    version: str
    no_at_fault_collisions: np.ndarray
    drivable_area_compliance: np.ndarray
    driving_direction_compliance: np.ndarray
    time_to_collision_within_bound: np.ndarray
    ego_progress: np.ndarray
    comfort: np.ndarray
    score: np.ndarray
    progress_raw_m: np.ndarray
    simulated_states: np.ndarray
    explanations: list[list[Explanation]]
    valid: np.ndarray
    reason: list[str | None]
    comfort_checks: np.ndarray  # (P, 6) booleans, order metrics.comfort.COMFORT_CHECKS
    ego_areas: np.ndarray  # (P, 41, 3) multiple lanes, non-drivable area, oncoming traffic
    time_to_at_fault_collision_s: np.ndarray  # (P,) inf where none
    time_to_ttc_infraction_s: np.ndarray
    traffic_light_compliance: np.ndarray | None = None
    lane_keeping: np.ndarray | None = None
    history_comfort: np.ndarray | None = None
    extended_comfort: np.ndarray | None = None
    epdms: np.ndarray | None = None
    reference: ScoreResult | None = field(default=None, repr=False)

    def __len__(self) -> int:
        return len(self.score)

    @property
    def columns(self) -> tuple[str, ...]:
        return V2_COLUMNS if self.version == "v2" else V1_COLUMNS

    def rows(self) -> list[dict]:
        """One dict per proposal with NAVSIM's result column names (plus ``valid`` and ``reason``)."""
        rows = []
        for i in range(len(self)):
            row = {name: float(getattr(self, name)[i]) for name in self.columns}
            row["valid"] = bool(self.valid[i])
            if self.reason[i]:
                row["reason"] = self.reason[i]
            rows.append(row)
        return rows

    def _per_row_fields(self) -> list[str]:
        """Names of the fields with one entry per proposal (arrays ``(P, ...)`` and lists)."""
        num = len(self.score)
        return [
            name
            for name, value in self.__dict__.items()
            if (type(value) is np.ndarray and value.ndim and len(value) == num) or type(value) is list
        ]

    def select(self, indices) -> ScoreResult:
        """The proposals ``indices`` as a result of their own: an index array copies them, a slice gives
        views."""
        rows = indices if isinstance(indices, slice) else np.asarray(indices)
        values = dict(self.__dict__)
        for name in self._per_row_fields():
            value = values[name]
            if type(value) is np.ndarray or isinstance(rows, slice):
                values[name] = value[rows]
            else:
                values[name] = [value[i] for i in rows]
        return ScoreResult(**values)

    def split(self, bounds) -> list[ScoreResult]:
        """The consecutive proposals ``bounds[i]:bounds[i + 1]`` as results of their own (views of this
        result's arrays: splitting a batch copies nothing)."""
        per_row = self._per_row_fields()
        fixed = {name: value for name, value in self.__dict__.items() if name not in per_row}
        columns = [(name, self.__dict__[name]) for name in per_row]
        return [
            ScoreResult(**fixed, **{name: value[start:end] for name, value in columns})
            for start, end in zip(bounds[:-1], bounds[1:], strict=True)
        ]


# --------------------------------------------------------------------------------------------------- scenes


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
            stopped[s, :n] = ~is_agent[s, :n] | (obs.first_speed() <= nc_metric.STOPPED_TRACK_SPEED)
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
            polygons=PackedPolygons(
                [scene.map.polygons for scene in scenes],
                [scene.map.bands for scene in scenes],
                [scene.map.index for scene in scenes],
            ),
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


def _scene_pack(scene: ScoringScene) -> ScenePack:
    """The pack of a single scene, cached on it (rasters and geometry are reused across calls)."""
    pack = getattr(scene, "_scoring_pack", None)
    if pack is None:
        pack = ScenePack.build([scene])
        scene._scoring_pack = pack
    return pack


def _box_contacts(boxes_at, ego_centres, frames, pack: ScenePack, row_scene, ego_radius: float) -> np.ndarray:
    """``(R, Q, N)`` whether the ego boxes ``boxes_at(r, q) -> (E, 4, 2)`` (centres ``(R, Q, 2)``) touch the
    objects of frame ``frames[q]`` of their scene; a bounding-circle test first, separating axes only for
    the close pairs (so boxes are only built for those)."""
    contacts = circles_touch(
        pack.centres,
        pack.radius,
        pack.usable,
        frames,
        row_scene,
        np.ascontiguousarray(ego_centres),
        ego_radius,
    )
    r, q, n = np.nonzero(contacts)
    if len(r):
        contacts[r, q, n] = rectangles_overlap(boxes_at(r, q), pack.corners[row_scene[r], frames[q], n])
    return contacts


def _type_name(type_id: int) -> str:
    return TrackType(int(type_id)).name


def _seconds(step) -> float | None:
    return None if not np.isfinite(step) else round(float(step) * REFERENCE_INTERVAL_S, 10)


def _explained_rows(mask: np.ndarray, explain: bool):
    """Rows to write explanations for (none when explanations are switched off)."""
    return np.flatnonzero(mask) if explain else ()


def _explained_pairs(mask: np.ndarray, explain: bool):
    return zip(*np.nonzero(mask), strict=True) if explain else ()


def _group_max(values: np.ndarray, groups: np.ndarray, num_groups: int) -> np.ndarray:
    out = np.full(num_groups, -np.inf)
    np.maximum.at(out, groups, values)
    return out


def score_states(
    scene: ScoringScene,
    states,
    profile="navsim-v1.1",
    semantics: str = "batch",
    version: str = "v1",
    reference_index: int = 0,
    valid: np.ndarray | None = None,
    reasons: list[str | None] | None = None,
    previous_states: np.ndarray | None = None,
    human: dict[str, float] | None = None,
    vehicle: VehicleParameters = PACIFICA,
    explain: bool = True,
) -> ScoreResult:
    """Score simulated states ``(P, 41, 11)`` in ``scene``.

    ``semantics``: "batch" normalises EP by the best masked progress of all proposals; "candidate" by
    the larger of each proposal's and row ``reference_index``'s. ``version``: "v1" (PDMS) or "v2" (EPDMS;
    ``previous_states`` give EC, ``human`` the human-filter row). Rows with ``valid`` False score 0.
    ``explain=False`` skips the per-row explanations (vocabulary scoring of thousands of plans)."""
    states = np.asarray(states, dtype=np.float64)
    if states.ndim != 3:
        raise InputError(f"states: expected shape (P, T, {NUM_STATES}), got {states.shape}")
    rows = np.zeros(len(states), dtype=np.int64)
    return _score_rows(
        _scene_pack(scene), states, rows, np.array([reference_index]), semantics, version, valid, reasons,
        previous_states, human, vehicle, explain,
    )  # fmt: skip


def _score_rows(
    pack: ScenePack,
    states: np.ndarray,
    row_scene: np.ndarray,
    reference_rows: np.ndarray,
    semantics: str,
    version: str,
    valid,
    reasons,
    previous_states,
    human,
    vehicle: VehicleParameters,
    explain: bool = True,
) -> ScoreResult:
    if version not in ("v1", "v2"):
        raise InputError(f"version must be 'v1' or 'v2', got {version!r}")
    if semantics not in ("batch", "candidate"):
        raise InputError(f"semantics must be 'batch' or 'candidate', got {semantics!r}")
    if states.ndim != 3 or states.shape[-1] != NUM_STATES or states.shape[1] < 2:
        raise InputError(f"states: expected shape (P, T, {NUM_STATES}), got {states.shape}")
    num, steps = states.shape[:2]
    valid = np.ones(num, dtype=bool) if valid is None else np.asarray(valid, dtype=bool)
    reasons = [None] * num if reasons is None else list(reasons)
    finite = np.isfinite(states).all(axis=(1, 2))
    for i in np.flatnonzero(~finite & valid):
        reasons[i] = f"proposal {i}: simulated states are not finite"
    valid = valid & finite
    if not valid.all():  # invalid rows keep their (finite) first state, so every array stays finite
        states = np.where(valid[:, None, None], states, np.nan_to_num(states[:, :1]))
    if pack.num_frames < steps:
        raise InputError(f"{pack.num_frames} observation frames, need at least {steps}")

    coords = ego_coords(states, vehicle)  # (R, T, 5, 2)
    ego_boxes, centres = coords[:, :, :4], coords[:, :, 4]
    # Points class-major (4 corners, centre, rear axle) x time, so that each polygon's relevant points
    # are one contiguous block: corners for roadblocks and car parks, + centre for lanes, + rear axle for
    # intersections.
    points = (
        np.concatenate([coords, states[:, :, None, :2]], axis=2)
        .transpose(0, 2, 1, 3)
        .reshape(num, 6 * steps, 2)
    )
    is_lane, is_drivable = pack.is_lane[row_scene], pack.is_drivable[row_scene]
    is_intersection = pack.is_intersection[row_scene]
    relevant = np.stack([is_lane | is_drivable] * 4 + [is_lane | is_intersection, is_intersection], axis=1)
    if len(pack.scenes) == 1:
        relevant = relevant[:1]  # every row has the same map
    contained = (
        pack.polygons.contains(points, row_scene, relevant).reshape(num, 6, steps, -1).transpose(0, 2, 1, 3)
    )
    in_polygons = contained[:, :, :5]  # (R, T, 5, K)
    areas = ego_area_flags(in_polygons, is_lane, is_drivable, pack.is_on_route[row_scene])
    risky_area = areas[..., MULTIPLE_LANES] | areas[..., NON_DRIVABLE_AREA]
    rear_axle_in_intersection = (contained[:, :, 5] & is_intersection[:, None]).any(axis=-1)
    centre_in_intersection = (in_polygons[:, :, 4] & is_intersection[:, None]).any(axis=-1)
    ego_radius = float(np.hypot(vehicle.half_length, vehicle.half_width))
    speeds = np.hypot(states[..., StateIndex.VELOCITY_X], states[..., StateIndex.VELOCITY_Y])
    explanations: list[list[Explanation]] = [[] for _ in range(num)]

    def describe(p, n) -> tuple[str, str]:
        s = row_scene[p]
        return str(pack.tokens[s][n]), _type_name(pack.types[s, n])

    # NC
    contacts = _box_contacts(
        lambda r, q: ego_boxes[r, q], centres, np.arange(steps), pack, row_scene, ego_radius
    )
    first_step = nc_metric.first_contact(contacts)
    p_idx, n_idx = np.nonzero(first_step >= 0)
    t_idx = first_step[p_idx, n_idx]
    collision_types = np.zeros(first_step.shape, dtype=np.int64)
    first_at_fault = np.zeros(first_step.shape, dtype=bool)
    if len(p_idx):
        s_idx = row_scene[p_idx]
        angle = relative_angle(states[p_idx, t_idx, :3], pack.centroids[s_idx, t_idx, n_idx])
        front = segment_overlaps_convex(
            coords[p_idx, t_idx, FRONT_LEFT],
            coords[p_idx, t_idx, FRONT_RIGHT],
            pack.corners[s_idx, t_idx, n_idx],
        )
        kinds = nc_metric.classify_collisions(speeds[p_idx, t_idx], pack.stopped[s_idx, n_idx], angle, front)
        collision_types[p_idx, n_idx] = kinds
        first_at_fault[p_idx, n_idx] = nc_metric.at_fault(kinds, risky_area[p_idx, t_idx])
    nc, collision_step = nc_metric.no_at_fault_collisions(
        first_step, first_at_fault, pack.is_agent[row_scene]
    )
    for p, n in _explained_pairs(first_at_fault & (first_step >= 0), explain):
        step = int(first_step[p, n])
        kind = nc_metric.CollisionType(collision_types[p, n]).name
        token, type_name = describe(p, n)
        explanations[p].append(
            Explanation(
                "no_at_fault_collisions", step, _seconds(step),
                f"at-fault {kind} with {type_name} {token} at {_seconds(step)} s",
                token=token, object_type=type_name, collision_type=kind,
            )
        )  # fmt: skip

    # DAC
    dac = drivable_area_compliance(areas)
    for p in _explained_rows(dac < 1.0, explain):
        step = int(np.argmax(areas[p, :, NON_DRIVABLE_AREA]))
        off_road = outside_corners(in_polygons[p : p + 1, step : step + 1], is_drivable[p : p + 1])[0, 0]
        names = tuple(CORNER_NAMES[c] for c in np.flatnonzero(off_road))
        explanations[p].append(
            Explanation(
                "drivable_area_compliance", step, _seconds(step),
                f"{', '.join(names)} corner(s) left the drivable area at {_seconds(step)} s", corners=names,
            )
        )  # fmt: skip

    # DDC
    windows = ddc_metric.oncoming_progress_windows(
        centres, areas, REFERENCE_INTERVAL_S, centre_in_intersection if version == "v2" else None
    )
    ddc = ddc_metric.driving_direction_compliance(windows)
    for p in _explained_rows(ddc < 1.0, explain):
        step = int(np.argmax(windows[p]))
        explanations[p].append(
            Explanation(
                "driving_direction_compliance", step, _seconds(step),
                f"{windows[p, step]:.2f} m against traffic within 1 s up to {_seconds(step)} s",
            )
        )  # fmt: skip

    # TTC
    last_step = steps - 1 if version == "v1" else min(steps - 1, V2_TTC_LAST_STEP)
    ttc_steps = np.arange(last_step + 1)
    offsets = np.array(ttc_metric.PROJECTION_STEPS)
    if pack.num_frames < last_step + 1 + offsets[-1]:
        raise InputError(f"{pack.num_frames} observation frames, TTC needs {last_step + 1 + offsets[-1]}")
    velocity = ttc_metric.projection_velocity(states[:, ttc_steps], speeds[:, ttc_steps])  # (R, T', 2)
    offset_s = ttc_metric.projection_offsets(REFERENCE_INTERVAL_S)
    d = len(offsets)
    projected_centres = centres[:, ttc_steps, None] + velocity[:, :, None] * offset_s[None, None, :, None]

    def projected_at(r, q):
        t, k = np.divmod(q, d)
        return ttc_metric.projected_boxes(ego_boxes[r, t], velocity[r, t], offset_s[k])

    event_frames = (ttc_steps[:, None] + offsets[None, :]).reshape(-1)
    events = _box_contacts(
        projected_at, projected_centres.reshape(num, -1, 2), event_frames, pack, row_scene, ego_radius
    ).reshape(num, len(ttc_steps), d, -1)
    events &= (speeds[:, ttc_steps] >= ttc_metric.STOPPED_SPEED)[:, :, None, None]
    first_flat = ttc_metric.first_event(events)
    first_violates = np.zeros(first_flat.shape, dtype=bool)
    p_idx, n_idx = np.nonzero(first_flat >= 0)
    if len(p_idx):
        t_idx = first_flat[p_idx, n_idx] // d
        frame = t_idx + offsets[first_flat[p_idx, n_idx] % d]
        angle = relative_angle(states[p_idx, t_idx, :3], pack.centroids[row_scene[p_idx], frame, n_idx])
        risky = risky_area[p_idx, t_idx] | rear_axle_in_intersection[p_idx, t_idx]
        first_violates[p_idx, n_idx] = ttc_metric.is_violation(angle, risky)
    ttc, ttc_step = ttc_metric.time_to_collision_within_bound(first_flat, first_violates, d)
    for p, n in _explained_pairs(first_violates, explain):
        step, delta = divmod(int(first_flat[p, n]), d)
        token, type_name = describe(p, n)
        explanations[p].append(
            Explanation(
                "time_to_collision_within_bound", step, _seconds(step),
                f"{type_name} {token} within {offsets[delta] / 10:.1f} s of the ego projected from {_seconds(step)} s",
                token=token, object_type=type_name,
            )
        )  # fmt: skip

    # EP (raw) and comfort
    measures = pack.centerlines.project(centres[:, [0, -1]], row_scene)
    progress = ep_metric.raw_progress(measures[:, 0], measures[:, 1])
    checks = comfort_metric.comfort_checks(states, REFERENCE_INTERVAL_S)
    c = comfort_metric.comfort(checks)

    zero = np.where(valid, 1.0, 0.0)
    nc, dac, ddc, ttc, c = nc * zero, dac * zero, ddc * zero, ttc * zero, c * zero
    extra: dict[str, np.ndarray] = {}
    if version == "v1":
        multiplier = nc * dac
    else:
        extra = _v2_terms(pack, states, centres, ego_boxes, in_polygons, row_scene, centre_in_intersection,
                          previous_states, vehicle, explanations, zero, explain)  # fmt: skip
        multiplier = nc * dac * ddc * extra["traffic_light_compliance"]
    masked = progress * multiplier
    if semantics == "batch":
        normaliser = _group_max(np.where(valid, masked, -np.inf), row_scene, len(pack.scenes))[row_scene]
    else:
        normaliser = np.maximum(masked, masked[reference_rows[row_scene]])
    if version == "v1":
        ep = ep_metric.ego_progress_v1(progress, multiplier, normaliser)
        score = pdm_score(nc, dac, ep, ttc, c, ddc)
    else:
        ep = ep_metric.ego_progress_v2(progress, normaliser) * zero
        columns = {
            "no_at_fault_collisions": nc,
            "drivable_area_compliance": dac,
            "driving_direction_compliance": ddc,
            "ego_progress": ep,
            "time_to_collision_within_bound": ttc,
            **extra,
        }
        if human is not None:
            columns = human_penalty_filter(columns, human)
            nc, dac, ddc = (columns[k] for k in V2_COLUMNS[:3])
            ep, ttc = columns["ego_progress"], columns["time_to_collision_within_bound"]
            extra = {k: columns[k] for k in extra}
        score = epdms_score(columns) * zero
        extra["epdms"] = score
    _explain_weighted(explanations, ep, progress, normaliser, multiplier, checks, c, explain)
    for i in np.flatnonzero(~valid):
        explanations[i] = [Explanation("valid", None, None, reasons[i] or "invalid proposal")]
    return ScoreResult(
        version=version,
        no_at_fault_collisions=nc,
        drivable_area_compliance=dac,
        driving_direction_compliance=ddc,
        time_to_collision_within_bound=ttc,
        ego_progress=ep,
        comfort=c,
        score=score,
        progress_raw_m=progress,
        simulated_states=states,
        explanations=explanations,
        valid=valid,
        reason=reasons,
        comfort_checks=checks,
        ego_areas=areas,
        time_to_at_fault_collision_s=collision_step * REFERENCE_INTERVAL_S,
        time_to_ttc_infraction_s=ttc_step * REFERENCE_INTERVAL_S,
        **extra,
    )


def _explain_weighted(explanations, ep, progress, normaliser, multiplier, checks, c, explain) -> None:
    for p in _explained_rows(ep < 1.0, explain):
        if multiplier[p] == 0.0 and ep[p] == 0.0:
            message = "ego progress is 0 because a multiplier (NC/DAC) failed"
        else:
            message = f"progress {progress[p]:.2f} m of the best {normaliser[p]:.2f} m"
        explanations[p].append(Explanation("ego_progress", None, None, message))
    for p in _explained_rows(c < 1.0, explain):
        failed = [name for name, ok in zip(comfort_metric.COMFORT_CHECKS, checks[p], strict=True) if not ok]
        explanations[p].append(
            Explanation("comfort", None, None, f"outside comfort bounds: {', '.join(failed)}")
        )


def _v2_terms(pack, states, centres, ego_boxes, in_polygons, row_scene, centre_in_intersection, previous_states,
              vehicle, explanations, zero, explain) -> dict[str, np.ndarray]:  # fmt: skip
    """TLC, LK, HC and EC for EPDMS. TLC: the ego box touches (shapely ``intersects``) an on-route red
    lane connector: a corner inside it, crossing edges, or the connector inside the box."""
    num, steps = states.shape[:2]
    red = np.zeros((num, steps), dtype=bool)
    hc = np.ones(num)
    for s, scene in enumerate(pack.scenes):
        rows = np.flatnonzero(row_scene == s)
        if scene.red_light_lane_ids is not None:
            for step in range(min(steps, len(scene.red_light_lane_ids))):
                lanes = (
                    np.isin(scene.map.ids, list(scene.red_light_lane_ids[step]))
                    & pack.is_lane[s, : len(scene.map)]
                )
                for k in np.flatnonzero(lanes):
                    corner_inside = in_polygons[rows, step, :4, k].any(axis=-1)
                    red[rows, step] |= boxes_touch_polygon(
                        ego_boxes[rows, step], scene.map.index.edges[k], corner_inside
                    )
        history = None if scene.human_history is None else scene.human_history.states
        hc[rows] = hc_metric.history_comfort(
            states[rows], history, vehicle.rear_axle_to_center, REFERENCE_INTERVAL_S
        )[0]
    tlc, tlc_step = tlc_metric.traffic_light_compliance(red)
    distance = pack.centerlines.distance(centres, row_scene)
    lk, lk_step = lk_metric.lane_keeping(distance, centre_in_intersection, REFERENCE_INTERVAL_S)
    ec = ec_metric.extended_comfort(states, previous_states)
    for p in _explained_rows(tlc < 1.0, explain):
        step = int(tlc_step[p])
        explanations[p].append(
            Explanation(
                "traffic_light_compliance", step, _seconds(step), f"entered a red light at {_seconds(step)} s"
            )
        )
    for p in _explained_rows(lk < 1.0, explain):
        step = int(lk_step[p])
        explanations[p].append(
            Explanation("lane_keeping", step, _seconds(step), f"more than 0.5 m off the centreline for 2 s by {_seconds(step)} s")
        )  # fmt: skip
    for p in _explained_rows(hc < 1.0, explain):
        explanations[p].append(
            Explanation("history_comfort", None, None, "uncomfortable with the logged past prepended")
        )
    for p in _explained_rows(ec < 1.0, explain):
        explanations[p].append(
            Explanation("extended_comfort", None, None, "inconsistent with the previous frame's plan")
        )
    return {
        "traffic_light_compliance": tlc * zero,
        "lane_keeping": lk * zero,
        "history_comfort": hc * zero,
        "extended_comfort": np.where(np.isnan(ec), ec, ec * zero),
    }


def scene_initial_state(scene: ScoringScene) -> np.ndarray:
    return initial_state_array(scene.ego_rear_axle, scene.ego_velocity, scene.ego_acceleration)


def score_plans(
    scene: ScoringScene,
    agent_plans_local,
    interval_s: float = 0.5,
    reference_poses_global=None,
    profile="navsim-v1.1",
    version: str = "v1",
    semantics: str = "candidate",
    reference_interval_s: float = REFERENCE_INTERVAL_S,
    previous_states: np.ndarray | None = None,
    human: dict[str, float] | None = None,
    explain: bool = True,
) -> ScoreResult:
    """Score agent plans ``(P, N, 3)`` (ego rear-axle frame, poses at t0 + k*interval_s) in ``scene``.

    ``reference_poses_global (M, 3)``: the PDM-Closed trajectory at ``reference_interval_s`` from t0, the EP
    normaliser. Default "candidate" semantics scores each plan as NAVSIM scores its agent output (plan +
    reference); "batch" normalises EP over all plans and the reference. Plans with NaN/inf poses score 0
    with a reason; the others are unaffected. The result has the P agent rows; ``result.reference`` holds
    the reference's own row. ``explain=False`` skips the explanations (faster for large vocabularies)."""
    plans, valid, reasons = validate_plans(agent_plans_local, "plan")
    safe_plans = np.where(valid[:, None, None], plans, 0.0)
    references = plan_to_reference(scene.ego_rear_axle, safe_plans, interval_s, scene.timestamp_us, profile)
    offset = 0
    if reference_poses_global is not None:
        reference = global_poses_to_reference(
            np.asarray(reference_poses_global, dtype=np.float64)[None],
            reference_interval_s,
            scene.timestamp_us,
            profile,
        )
        references = np.concatenate([reference, references])
        valid = np.concatenate([[True], valid])
        reasons = [None, *reasons]
        offset = 1
    elif semantics == "candidate":
        raise InputError("candidate semantics normalise EP against a reference: pass reference_poses_global")
    states = simulate(scene_initial_state(scene), references, profile)
    result = score_states(
        scene,
        states,
        profile,
        semantics,
        version,
        0,
        valid,
        reasons,
        previous_states=previous_states,
        human=human,
        explain=explain,
    )
    if offset == 0:
        return result
    agents = result.select(np.arange(1, len(result)))
    agents.reference = result.select([0])
    return agents


# ------------------------------------------------------------------------------------------- parity cases

CASE_OUTPUT_FORMAT = "navsim-lite-score-cases/1"
_AREA_NAMES = ("multiple_lanes", "non_drivable_area", "oncoming_traffic")


def _finite_or_none(value: float) -> float | None:
    return float(value) if np.isfinite(value) else None


def _states_dict(states: np.ndarray) -> dict[str, list[float]]:
    from navsim_lite.simulation.state import STATE_FIELDS

    return {name: states[:, i].tolist() for i, name in enumerate(STATE_FIELDS)}


def _proposal_block(result: ScoreResult, row: int, reference: np.ndarray) -> dict:
    metrics = {name: float(getattr(result, name)[row]) for name in V1_COLUMNS}
    return {
        "metrics": metrics,
        "progress_raw_m": float(result.progress_raw_m[row]),
        "multiplier_product": float(result.no_at_fault_collisions[row] * result.drivable_area_compliance[row]),
        "time_to_at_fault_collision_s": _finite_or_none(result.time_to_at_fault_collision_s[row]),
        "time_to_ttc_infraction_s": _finite_or_none(result.time_to_ttc_infraction_s[row]),
        "comfort_checks": dict(zip(comfort_metric.COMFORT_CHECKS, map(bool, result.comfort_checks[row]), strict=True)),
        "ego_areas": {name: result.ego_areas[row, :, i].tolist() for i, name in enumerate(_AREA_NAMES)},
        "reference_states": {"x": reference[:, 0].tolist(), "y": reference[:, 1].tolist(), "heading": reference[:, 2].tolist()},
        "simulated_states": _states_dict(result.simulated_states[row]),
        "explanations": [e.as_dict() for e in result.explanations[row]],
    }  # fmt: skip


def score_case(case: dict, source: str = "<case>", profile="navsim-v1.1") -> dict:
    """Score one parity case (../shared/parity/README.md format) as NAVSIM's ``pdm_score`` does: the
    PDM-Closed trajectory and the agent plan as a batch of two. Returns the output record, with the key
    names of the official ``.out.json`` (``agent``, ``simulated_states``, ``proposals``)."""
    scene = ScoringScene.from_case(case, source)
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
        if isinstance(value, bool) or not isinstance(value, int | float) or not value > 0:
            raise InputError(f"{source}: {key}.interval_length: must be a positive number, got {value!r}")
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


def case_deltas(record: dict, oracle: dict) -> dict[str, float]:
    """Largest absolute differences between a `score_case` record and an official ``.out.json``: per agent
    metric, the simulated states (max over fields and steps, metres/radians) and the discrete flags."""
    from navsim_lite.simulation.state import STATE_FIELDS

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


def score_scenes(
    scenes: list[ScoringScene],
    agent_plans_local: list,
    reference_poses_global: list,
    interval_s: float = 0.5,
    profile="navsim-v1.1",
    version: str = "v1",
    semantics: str = "candidate",
    reference_interval_s: float = REFERENCE_INTERVAL_S,
    explain: bool = True,
) -> list[ScoreResult]:
    """`score_plans` for many scenes at once: all plans of all scenes are simulated in one batch and
    checked in one vectorised pass (each against its own scene). ``agent_plans_local[i]`` is ``(P_i, N, 3)``
    and ``reference_poses_global[i]`` the PDM-Closed trajectory of ``scenes[i]``; returns one result per
    scene, equal to what `score_plans` gives for it alone."""
    if not (len(scenes) == len(agent_plans_local) == len(reference_poses_global)):
        raise InputError("score_scenes: scenes, plans and reference trajectories must have the same length")
    plan_sets, valid, reasons, row_scene, reference_rows = [], [], [], [], []
    for s, (scene, plans) in enumerate(zip(scenes, agent_plans_local, strict=True)):
        plans, plan_valid, plan_reasons = validate_plans(plans, f"scene {scene.name}: plan")
        plan_sets.append(np.where(plan_valid[:, None, None], plans, 0.0))
        reference_rows.append(len(row_scene))
        valid.extend([True, *plan_valid])
        reasons.extend([None, *plan_reasons])
        row_scene.extend([s] * (1 + len(plans)))
    row_scene = np.array(row_scene, dtype=np.int64)
    reference_rows = np.array(reference_rows)
    is_agent_row = np.ones(len(row_scene), dtype=bool)
    is_agent_row[reference_rows] = False
    origins = np.stack([scene.ego_rear_axle for scene in scenes])[row_scene]
    stamps = np.array([scene.timestamp_us for scene in scenes], dtype=np.int64)[row_scene]
    references = np.empty((len(row_scene), NUM_REFERENCE_POSES, 3))
    if len({p.shape[1:] for p in plan_sets}) == 1 and len({np.shape(r) for r in reference_poses_global}) == 1:
        # one conversion call for all rows (per-row origins and timestamps)
        agent_rows = np.flatnonzero(is_agent_row)
        references[agent_rows] = plan_to_reference(
            origins[agent_rows], np.concatenate(plan_sets), interval_s, stamps[agent_rows], profile
        )
        references[reference_rows] = global_poses_to_reference(
            np.stack([np.asarray(r, dtype=np.float64) for r in reference_poses_global]),
            reference_interval_s, stamps[reference_rows], profile,
        )  # fmt: skip
    else:
        for s, (scene, plans, reference) in enumerate(
            zip(scenes, plan_sets, reference_poses_global, strict=True)
        ):
            start = reference_rows[s]
            references[start] = global_poses_to_reference(
                np.asarray(reference, dtype=np.float64)[None],
                reference_interval_s,
                scene.timestamp_us,
                profile,
            )[0]
            references[start + 1 : start + 1 + len(plans)] = plan_to_reference(
                scene.ego_rear_axle, plans, interval_s, scene.timestamp_us, profile
            )
    initial = np.stack([scene_initial_state(scene) for scene in scenes])[row_scene]
    states = simulate(initial, references, profile)
    pack = ScenePack.concatenate([_scene_pack(scene) for scene in scenes])
    result = _score_rows(
        pack, states, row_scene, np.array(reference_rows), semantics, version, np.array(valid), reasons, None,
        None, PACIFICA, explain,
    )  # fmt: skip
    # each scene's rows: its reference, then its agents
    blocks = result.split(
        [*(row for start in reference_rows.tolist() for row in (start, start + 1)), len(row_scene)]
    )
    for reference, agents in zip(blocks[0::2], blocks[1::2], strict=True):
        agents.reference = reference
    return blocks[1::2]
