"""Geometry checks of the human log, independent of the scorer: does the recorded ego keep all four
corners on the drivable area, and does its box overlap another object's, over each token's 4 s
scoring horizon? A real human failing either almost always means an import error (map coverage, box
sizes, heading noise, ego dimensions).

Overlaps are classified as nuPlan does for NAVSIM's NC (pdm-score.md §3.1) at the first contact with
each object: a stopped ego or a contact at the ego's rear is not the ego's fault; a contact with a
stopped object or at the ego's front is; lateral contacts depend on lane context and are counted
apart.
"""

from __future__ import annotations

from collections import Counter
from dataclasses import dataclass, field

import numpy as np

from navsim_lite.geometry.boxes import box_corners, corners_of_boxes, rectangles_overlap
from navsim_lite.scene import Log, parse_token
from navsim_lite.scenes.importers.convert import ego_centres
from navsim_lite.scenes.importers.mapping import MapIndex

SCORING_HORIZON_TICKS = 40  # 4 s at 10 Hz, as the scorer simulates
STOPPED_SPEED = 5e-3  # m/s, NAVSIM's stopped-speed threshold
EDGE_DEPTH = 0.02  # m: thickness of the bumper strips that tell front from rear contacts
CONTACT_KINDS = ("stopped_ego", "stopped_track", "active_front", "active_rear", "active_lateral")
AT_FAULT_KINDS = ("stopped_track", "active_front")


@dataclass
class HumanCheck:
    """Tokens whose human ego leaves the drivable area or overlaps another box within the horizon."""

    tokens: int = 0
    off_drivable: list[str] = field(default_factory=list)
    overlapping: list[str] = field(default_factory=list)
    at_fault: list[str] = field(default_factory=list)  # an overlap NC would blame on the ego
    contacts: Counter = field(default_factory=Counter)  # first contact per (token, object) by kind

    def merge(self, other: HumanCheck) -> None:
        self.tokens += other.tokens
        self.off_drivable += other.off_drivable
        self.overlapping += other.overlapping
        self.at_fault += other.at_fault
        self.contacts += other.contacts


def _bumper(centres: np.ndarray, length: float, width: float, sign: float) -> np.ndarray:
    """Corners ``(T, 4, 2)`` of a thin strip along the ego's front (sign +1) or rear (-1) edge."""
    offset = sign * (length - EDGE_DEPTH) / 2
    x = centres[:, 0] + offset * np.cos(centres[:, 2])
    y = centres[:, 1] + offset * np.sin(centres[:, 2])
    return box_corners(np.stack([x, y], axis=-1), centres[:, 2], EDGE_DEPTH / 2, width / 2)


def check_human(log: Log, tokens: list[str], index: MapIndex) -> HumanCheck:
    centres = ego_centres(log)
    length, width = log.vehicle.length, log.vehicle.width
    corners = box_corners(centres[:, :2], centres[:, 2], length / 2, width / 2)  # (T, 4, 2)
    corner_on = index.drivable.contains_any(corners.reshape(-1, 2)).reshape(-1, 4).all(axis=1)  # (T,)
    tracks = log.tracks
    other = corners_of_boxes(np.stack([tracks.x, tracks.y, tracks.heading, tracks.length, tracks.width], -1))
    overlap = rectangles_overlap(corners[:, None], other) & tracks.valid  # (T, N)
    front = rectangles_overlap(_bumper(centres, length, width, 1.0)[:, None], other)
    rear = rectangles_overlap(_bumper(centres, length, width, -1.0)[:, None], other)
    ego_speed = np.hypot(log.ego.vx, log.ego.vy)
    track_speed = np.hypot(tracks.vx, tracks.vy)
    result = HumanCheck(tokens=len(tokens))
    for token in tokens:
        _, tick = parse_token(token)
        horizon = slice(tick, tick + SCORING_HORIZON_TICKS + 1)
        if not corner_on[horizon].all():
            result.off_drivable.append(token)
        window = overlap[horizon]
        if not window.any():
            continue
        result.overlapping.append(token)
        kinds = []
        for j in np.flatnonzero(window.any(axis=0)):
            t = tick + int(np.argmax(window[:, j]))
            if ego_speed[t] <= STOPPED_SPEED:
                kind = "stopped_ego"
            elif track_speed[t, j] <= STOPPED_SPEED:
                kind = "stopped_track"
            elif front[t, j]:
                kind = "active_front"
            elif rear[t, j]:
                kind = "active_rear"
            else:
                kind = "active_lateral"
            kinds.append(kind)
        result.contacts.update(kinds)
        if any(k in AT_FAULT_KINDS for k in kinds):
            result.at_fault.append(token)
    return result
