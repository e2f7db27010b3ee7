"""The proposal side of scoring: R simulated proposals, each in its own scene of a `ScenePack`, and the
per-step ego geometry several metrics share, each computed once on first use (a metric that never asks
for polygon containment never pays for it). This is what every metric's ``evaluate`` receives.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np

from navsim_lite.geometry.boxes import ego_coords, first_box_contacts, nearest_boxes
from navsim_lite.metrics.ego_area import MULTIPLE_LANES, NON_DRIVABLE_AREA
from navsim_lite.scene.tracks import TrackType
from navsim_lite.scene.vehicle import VehicleParameters
from navsim_lite.scoring.pack import ScenePack
from navsim_lite.simulation.state import StateIndex


@dataclass(eq=False)
class ProposalRows:
    """Shapes: ``states (R, T, 11)`` (finite; invalid rows hold their first state), ``row_scene (R,)`` the
    pack scene of each row, ``reference_rows (S,)`` the row of each scene's reference proposal (EP's
    normaliser in "candidate" semantics), ``valid (R,)``, ``previous_states`` the previous frame's states
    ``(R, T, 11)`` or ``(T, 11)`` (v2 EC) or None. ``multipliers``: the names of the score formula's
    multipliers, which mask EP."""

    pack: ScenePack
    states: np.ndarray
    row_scene: np.ndarray
    reference_rows: np.ndarray
    valid: np.ndarray
    version: str
    semantics: str
    multipliers: tuple[str, ...]
    vehicle: VehicleParameters
    previous_states: np.ndarray | None
    explain: bool
    interval_s: float

    @property
    def num_rows(self) -> int:
        return self.states.shape[0]

    @property
    def num_steps(self) -> int:
        return self.states.shape[1]

    @cached_property
    def coords(self) -> np.ndarray:
        """``(R, T, 5, 2)`` ego corners FL, RL, RR, FR and the box centre."""
        return ego_coords(self.states, self.vehicle)

    @property
    def ego_boxes(self) -> np.ndarray:
        """``(R, T, 4, 2)`` ego corners."""
        return self.coords[:, :, :4]

    @property
    def centres(self) -> np.ndarray:
        """``(R, T, 2)`` ego box centres."""
        return self.coords[:, :, 4]

    @cached_property
    def speeds(self) -> np.ndarray:
        """``(R, T)`` ego speed at the rear axle."""
        return np.hypot(self.states[..., StateIndex.VELOCITY_X], self.states[..., StateIndex.VELOCITY_Y])

    @cached_property
    def ego_radius(self) -> float:
        """Bounding-circle radius of the ego box."""
        return float(np.hypot(self.vehicle.half_length, self.vehicle.half_width))

    def containment(self, rows=slice(None), steps=slice(None)) -> np.ndarray:
        """``(R', T', 6, K)`` strict containment of the 4 corners, the centre and the rear axle of ``rows``
        at ``steps`` in each map polygon of the row's scene (only where a metric reads it: corners for
        lanes, roadblocks and car parks, + centre for lanes and intersections, + rear axle for
        intersections; elsewhere False). Dense, so for a few rows (explanations, red lights); the flags
        every metric reads come from `area_flags`."""
        coords, states = self.coords[rows, steps], self.states[rows, steps]
        row_scene = self.row_scene[rows]
        num, num_steps = coords.shape[:2]
        # Points class-major (4 corners, centre, rear axle) x time, so that each polygon's relevant points
        # are one contiguous block.
        points = (
            np.concatenate([coords, states[:, :, None, :2]], axis=2)
            .transpose(0, 2, 1, 3)
            .reshape(num, 6 * num_steps, 2)
        )
        is_lane, is_drivable, is_intersection = (
            self.pack.is_lane[row_scene],
            self.pack.is_drivable[row_scene],
            self.pack.is_intersection[row_scene],
        )
        relevant = np.stack(
            [is_lane | is_drivable] * 4 + [is_lane | is_intersection, is_intersection], axis=1
        )
        contained = self.pack.polygons.contains(points, row_scene, relevant)
        return contained.reshape(num, 6, num_steps, -1).transpose(0, 2, 1, 3)

    def corners_off_drivable(self, row: int, step: int) -> np.ndarray:
        """``(4,)`` which ego corners (FL, RL, RR, FR) of ``row`` at ``step`` lie in no drivable polygon of
        its scene (DAC's explanations), from the compiled containment pass (`area_flags`)."""
        return self.area_flags[row, step, 5:]

    @cached_property
    def in_polygons(self) -> np.ndarray:
        """``(R, T, 5, K)`` strict containment of the 4 corners and the centre (dense: see `containment`)."""
        return self.containment()[:, :, :5]

    @cached_property
    def area_flags(self) -> np.ndarray:
        """``(R, T, 9)``: the three ego-area flags (`metrics.ego_area`), centre in an intersection, rear
        axle in an intersection, and each corner (FL, RL, RR, FR) in no drivable polygon, straight from the
        compiled containment pass (`PackedPolygons.area_flags`)."""
        pack = self.pack
        return pack.polygons.area_flags(self.coords, self.states[..., :2], self.row_scene, pack.layer_masks)

    @property
    def ego_areas(self) -> np.ndarray:
        """``(R, T, 3)`` multiple lanes, non-drivable area, oncoming traffic (`metrics.ego_area`)."""
        return self.area_flags[..., :3]

    @cached_property
    def risky_area(self) -> np.ndarray:
        """``(R, T)`` the ego straddles lanes or is off the drivable area."""
        return self.ego_areas[..., MULTIPLE_LANES] | self.ego_areas[..., NON_DRIVABLE_AREA]

    @property
    def rear_axle_in_intersection(self) -> np.ndarray:
        return self.area_flags[..., 4]

    @property
    def centre_in_intersection(self) -> np.ndarray:
        return self.area_flags[..., 3]

    def first_contacts(
        self,
        num_steps: int,
        velocity: np.ndarray | None = None,
        offsets_s: np.ndarray | None = None,
        frame_offsets: np.ndarray | None = None,
        active: np.ndarray | None = None,
    ) -> np.ndarray:
        """``(R, N)`` (N: `ScenePack.max_objects`) the first event ``t * D + d`` (-1: none) at which the ego box of step t < ``num_steps``,
        moved by ``velocity (R, T, 2)`` times ``offsets_s[d]``, touches the objects of frame
        ``t + frame_offsets[d]`` of its scene, over the steps where ``active (R, T)``
        (`boxes.first_box_contacts`). Defaults: the boxes as they are, at their own frame, every step."""
        pack = self.pack
        frame_offsets = (
            np.zeros(1, dtype=np.int64)
            if frame_offsets is None
            else np.asarray(frame_offsets, dtype=np.int64)
        )
        if velocity is None:
            velocity = np.zeros((self.num_rows, num_steps, 2))
        if active is None:
            active = np.ones((self.num_rows, num_steps), dtype=bool)
        velocity = np.ascontiguousarray(velocity, dtype=np.float64)
        offsets_s = np.zeros(1) if offsets_s is None else np.asarray(offsets_s, dtype=np.float64)
        active = np.ascontiguousarray(active)
        extent, extent_known = pack.contact_extents(self.ego_radius, num_steps, frame_offsets)
        out = np.full((self.num_rows, pack.max_objects), -2, dtype=np.int64)  # -2: to search
        return pack.objects.read_by(lambda objects: first_box_contacts(
            self.coords, velocity, offsets_s, frame_offsets, active, self.ego_radius,
            objects, pack.centre_extents, pack.object_start, self.row_scene, extent, extent_known, out,
        ), self.num_rows)  # fmt: skip

    def closest_approach(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The exact smallest distance ``(R,)`` between each row's ego box and the objects of its scene at
        the same step over the horizon (inf where there are none), and its step and object ``(R,)`` (-1)."""
        pack = self.pack
        rows = self.num_rows
        found = np.full(rows, np.inf), np.full(rows, -2, dtype=np.int64), np.full(rows, -1, dtype=np.int64)
        return pack.objects.read_by(lambda objects: nearest_boxes(
            self.ego_boxes, self.centres, self.ego_radius, objects, pack.centre_extents,
            pack.object_start, self.row_scene, *found,
        ), self.num_rows)  # fmt: skip

    def describe(self, row: int, obj: int) -> tuple[str, str]:
        """Token and track-type name of object ``obj`` of row ``row``'s scene."""
        s = self.row_scene[row]
        return str(self.pack.tokens[s][obj]), _TYPE_NAMES[
            int(self.pack.types[self.pack.object_index(s, obj)])
        ]


_TYPE_NAMES = {int(kind): kind.name for kind in TrackType}  # a lookup, not an enum call per explanation
