"""The proposal side of scoring: R simulated proposals, each in its own scene of a `ScenePack`, and the
per-step ego geometry several metrics share, each computed once on first use (a metric that never asks
for polygon containment never pays for it). This is what every metric's ``evaluate`` receives.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np

from navsim_lite.geometry.boxes import circles_touch, ego_coords, nearest_boxes, rectangles_overlap
from navsim_lite.metrics.ego_area import MULTIPLE_LANES, NON_DRIVABLE_AREA, ego_area_flags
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

    @property
    def ego_radius(self) -> float:
        """Bounding-circle radius of the ego box."""
        return float(np.hypot(self.vehicle.half_length, self.vehicle.half_width))

    @cached_property
    def is_lane(self) -> np.ndarray:
        """``(R, K)`` per row: which polygons of its scene are lanes or lane connectors."""
        return self.pack.is_lane[self.row_scene]

    @cached_property
    def is_drivable(self) -> np.ndarray:
        return self.pack.is_drivable[self.row_scene]

    @cached_property
    def is_intersection(self) -> np.ndarray:
        return self.pack.is_intersection[self.row_scene]

    @cached_property
    def _containment(self) -> np.ndarray:
        """``(R, T, 6, K)`` strict containment of the 4 corners, the centre and the rear axle in each map
        polygon of the row's scene (only where a metric reads it: corners for roadblocks and car parks,
        + centre for lanes, + rear axle for intersections; elsewhere False)."""
        num, steps = self.num_rows, self.num_steps
        # Points class-major (4 corners, centre, rear axle) x time, so that each polygon's relevant points
        # are one contiguous block.
        points = (
            np.concatenate([self.coords, self.states[:, :, None, :2]], axis=2)
            .transpose(0, 2, 1, 3)
            .reshape(num, 6 * steps, 2)
        )
        is_lane, is_drivable, is_intersection = self.is_lane, self.is_drivable, self.is_intersection
        relevant = np.stack(
            [is_lane | is_drivable] * 4 + [is_lane | is_intersection, is_intersection], axis=1
        )
        if len(self.pack.scenes) == 1:
            relevant = relevant[:1]  # every row has the same map
        contained = self.pack.polygons.contains(points, self.row_scene, relevant)
        return contained.reshape(num, 6, steps, -1).transpose(0, 2, 1, 3)

    @property
    def in_polygons(self) -> np.ndarray:
        """``(R, T, 5, K)`` strict containment of the 4 corners and the centre."""
        return self._containment[:, :, :5]

    @cached_property
    def ego_areas(self) -> np.ndarray:
        """``(R, T, 3)`` multiple lanes, non-drivable area, oncoming traffic (`metrics.ego_area`)."""
        return ego_area_flags(
            self.in_polygons, self.is_lane, self.is_drivable, self.pack.is_on_route[self.row_scene]
        )

    @cached_property
    def risky_area(self) -> np.ndarray:
        """``(R, T)`` the ego straddles lanes or is off the drivable area."""
        return self.ego_areas[..., MULTIPLE_LANES] | self.ego_areas[..., NON_DRIVABLE_AREA]

    @cached_property
    def rear_axle_in_intersection(self) -> np.ndarray:
        return (self._containment[:, :, 5] & self.is_intersection[:, None]).any(axis=-1)

    @cached_property
    def centre_in_intersection(self) -> np.ndarray:
        return (self.in_polygons[:, :, 4] & self.is_intersection[:, None]).any(axis=-1)

    def box_contacts(self, boxes_at, ego_centres: np.ndarray, frames: np.ndarray) -> np.ndarray:
        """``(R, Q, N)`` whether the ego boxes ``boxes_at(r, q) -> (E, 4, 2)`` (centres ``(R, Q, 2)``) touch
        the objects of frame ``frames[q]`` of their scene; a bounding-circle test first, separating axes
        only for the close pairs (so boxes are only built for those)."""
        pack = self.pack
        contacts = circles_touch(
            pack.centres,
            pack.radius,
            pack.usable,
            frames,
            self.row_scene,
            np.ascontiguousarray(ego_centres),
            self.ego_radius,
        )
        r, q, n = np.nonzero(contacts)
        if len(r):
            contacts[r, q, n] = rectangles_overlap(
                boxes_at(r, q), pack.corners[self.row_scene[r], frames[q], n]
            )
        return contacts

    def closest_approach(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The exact smallest distance ``(R,)`` between each row's ego box and the objects of its scene at
        the same step over the horizon (inf where there are none), and its step and object ``(R,)`` (-1)."""
        pack = self.pack
        return nearest_boxes(
            self.ego_boxes, self.centres, pack.corners, pack.centres, pack.usable, self.row_scene
        )

    def describe(self, row: int, obj: int) -> tuple[str, str]:
        """Token and track-type name of object ``obj`` of row ``row``'s scene."""
        s = self.row_scene[row]
        return str(self.pack.tokens[s][obj]), TrackType(int(self.pack.types[s, obj])).name
