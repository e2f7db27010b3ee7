"""The compiled kernels of PDM-Closed's leading-agent search round exactly as the numpy code they replaced:
the metric cache's reference must not change by one bit. Pairs are drawn where rounding decides: boxes
that share an edge or a corner, far from the origin (map coordinates), and a corridor with objects
grazing it."""

import numpy as np

from navsim_lite.geometry.boxes import (
    convex_distance,
    convex_overlap,
    corners_of_boxes,
    quads_distance,
    quads_overlap,
)
from navsim_lite.geometry.polylines import Path
from navsim_lite.planning.idm import Corridor


def _touching_pairs(rng, count: int, origin: float) -> tuple[np.ndarray, np.ndarray]:
    """Box pairs (x, y, heading, length, width) side by side or end to end at exactly the touching
    distance (up to a few ulps), corner to corner, or overlapping, around ``origin``."""
    a = np.column_stack(
        [
            origin + rng.uniform(-50, 50, (count, 2)),
            rng.uniform(-np.pi, np.pi, count),
            rng.uniform(0.5, 12.0, count),
            rng.uniform(0.5, 3.0, count),
        ]
    )
    b = a.copy()
    b[:, 3:] = rng.uniform(0.5, 5.0, (count, 2))
    kind = rng.integers(0, 3, count)
    along = np.where(kind == 0, (a[:, 3] + b[:, 3]) / 2, np.where(kind == 1, 0.0, (a[:, 3] + b[:, 3]) / 2))
    across = np.where(kind == 0, 0.0, np.where(kind == 1, (a[:, 4] + b[:, 4]) / 2, (a[:, 4] + b[:, 4]) / 2))
    scale = 1.0 + rng.integers(-3, 4, count) * np.finfo(float).eps  # a few ulps either side of touching
    along, across = along * scale, across * scale
    cos, sin = np.cos(a[:, 2]), np.sin(a[:, 2])
    b[:, 0] = a[:, 0] + along * cos - across * sin
    b[:, 1] = a[:, 1] + along * sin + across * cos
    b[:, 2] += rng.choice([0.0, np.pi / 2, 1e-9, rng.uniform(-np.pi, np.pi)], count)
    return corners_of_boxes(a), corners_of_boxes(b)


def test_quads_overlap_and_distance_are_convex_overlap_and_distance_bit_for_bit():
    rng = np.random.default_rng(15)
    for origin in (0.0, 3.5e5, 4.1e6):
        a, b = _touching_pairs(rng, 3000, origin)
        overlap = convex_overlap(a, b)
        assert 0.2 < overlap.mean() < 0.8  # both outcomes, many at the boundary
        np.testing.assert_array_equal([quads_overlap(p, q) for p, q in zip(a, b, strict=True)], overlap)
        expected = convex_distance(a[:, None], b[None, :50])
        np.testing.assert_array_equal(quads_distance(a, b[:50]), expected)


def _numpy_corridor_hits(corridor: Corridor, object_corners: np.ndarray) -> np.ndarray:
    """The numpy search the kernel replaced: a distance pre-filter, then `convex_overlap` near each object."""
    hits = np.zeros(len(object_corners), dtype=bool)
    centres = object_corners.mean(axis=1)
    radius = np.linalg.norm(object_corners - centres[:, None], axis=-1).max(axis=1)
    near = np.linalg.norm(centres[:, None] - corridor.centres[None], axis=-1) <= (
        radius[:, None] + corridor.reach
    )
    obj, rect = np.nonzero(near)
    np.logical_or.at(hits, obj, convex_overlap(corridor.corners[rect], object_corners[obj]))
    return hits


def test_corridor_hits_are_the_numpy_search():
    rng = np.random.default_rng(16)
    s = np.linspace(0.0, 80.0, 81)
    points = np.column_stack([3.5e5 + s, 4.1e6 + 8.0 * np.sin(s / 15.0)])
    corridor = Corridor(Path.from_points(points), 5.0, 60.0, width=2.3)
    # objects beside the corridor, from inside its edge to well outside it
    rect = rng.integers(0, len(corridor.centres), 3000)
    along = corridor.corners[rect, 0] - corridor.corners[rect, 1]  # front left - rear left
    normal = np.column_stack([-along[:, 1], along[:, 0]]) / np.linalg.norm(along, axis=1)[:, None]
    size = rng.uniform(0.5, 5.0, (3000, 2))
    offset = 1.15 + rng.uniform(0.2, 2.0, 3000) * np.hypot(size[:, 0], size[:, 1]) / 2
    centre = corridor.centres[rect] + (offset * rng.choice([-1.0, 1.0], 3000))[:, None] * normal
    heading = rng.uniform(-np.pi, np.pi, 3000)
    objects = corners_of_boxes(np.column_stack([centre, heading, size]))
    expected = _numpy_corridor_hits(corridor, objects)
    assert 0.2 < expected.mean() < 0.8
    np.testing.assert_array_equal(corridor.intersects(objects), expected)
