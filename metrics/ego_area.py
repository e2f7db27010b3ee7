"""Ego-area flags (``_calculate_ego_area``, pdm-score.md §3.0), used by NC, TTC, DDC and DAC. The layers
are the scene model's ``LANE_LAYERS`` and ``DRIVABLE_LAYERS`` (`navsim_lite.scene.map`)."""

from __future__ import annotations

import numpy as np

MULTIPLE_LANES, NON_DRIVABLE_AREA, ONCOMING_TRAFFIC = range(3)


def ego_area_flags(
    in_polygons: np.ndarray, is_lane: np.ndarray, is_drivable: np.ndarray, is_on_route: np.ndarray
) -> np.ndarray:
    """Flags ``(P, T, 3)`` (multiple lanes, non-drivable area, oncoming traffic) from the strict containment
    ``in_polygons (P, T, 5, K)`` of the ego's 4 corners and centre in K map polygons; the layer masks
    ``(K,)`` or ``(P, K)`` say which polygons are lanes / lane connectors, drivable (ROADBLOCK,
    INTERSECTION, DRIVABLE_AREA, CARPARK_AREA) and on-route lanes.

    - multiple lanes: more than one lane polygon holds a corner, and no lane polygon holds all four;
    - non-drivable area: some corner lies in no drivable polygon;
    - oncoming traffic: the centre lies in no on-route lane polygon (any off-route lane counts).

    This is the definition; the scorer computes the same flags in one compiled pass without the dense
    containment (`PackedPolygons.area_flags`), and tests hold that pass to this function."""
    is_lane, is_drivable, is_on_route = (
        np.asarray(m)[..., None, :] for m in (is_lane, is_drivable, is_on_route)
    )
    corners = in_polygons[..., :4, :].view(np.uint8)  # (P, T, 4, K) as 0/1 counts
    corner_counts = corners[..., 0, :] + corners[..., 1, :] + corners[..., 2, :] + corners[..., 3, :]
    lanes_touched = np.count_nonzero(corner_counts.astype(bool) & is_lane, axis=-1)  # (P, T)
    lane_holds_all = ((corner_counts == 4) & is_lane).any(axis=-1)
    multiple = (lanes_touched > 1) & ~lane_holds_all
    drivable = corners.astype(bool) & is_drivable[..., None, :]
    non_drivable = ~drivable.any(axis=-1).all(axis=-1)
    oncoming = ~(in_polygons[..., 4, :] & is_on_route).any(axis=-1)
    return np.stack([multiple, non_drivable, oncoming], axis=-1)


def outside_corners(in_polygons: np.ndarray, is_drivable: np.ndarray) -> np.ndarray:
    """``(P, T, 4)`` corners (FL, RL, RR, FR) inside no drivable polygon, for DAC explanations."""
    return ~(in_polygons[..., :4, :] & np.asarray(is_drivable)[..., None, None, :]).any(axis=-1)
