"""An independent check of the scorer's collision kernel against python-fcl (a well-kept collision
library): random oriented boxes, thousands of pairs; the separating-axis overlap, the planner's convex
distance and the compiled rectangle distance behind the scorer's clearance column agree with fcl on every
pair."""

import numpy as np
import pytest

from navsim_lite.geometry.boxes import (
    convex_distance,
    corners_of_boxes,
    rectangle_distance,
    rectangles_overlap,
)

fcl = pytest.importorskip("fcl")

NUM_PAIRS = 3000


def _fcl_box(box: np.ndarray):
    x, y, heading, length, width = box
    c, s = np.cos(heading), np.sin(heading)
    rotation = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    return fcl.CollisionObject(fcl.Box(length, width, 1.0), fcl.Transform(rotation, np.array([x, y, 0.0])))


def _random_boxes(rng, count: int) -> np.ndarray:
    """Boxes (x, y, heading, length, width) from pedestrians to trucks, placed so that about half the
    pairs touch."""
    centres = rng.uniform(-4.5, 4.5, (count, 2))
    headings = rng.uniform(-np.pi, np.pi, (count, 1))
    sizes = np.column_stack([rng.uniform(0.5, 12.0, count), rng.uniform(0.5, 3.0, count)])
    return np.column_stack([centres, headings, sizes])


def test_separating_axes_and_fcl_agree_on_every_pair():
    rng = np.random.default_rng(14)
    a, b = _random_boxes(rng, NUM_PAIRS), _random_boxes(rng, NUM_PAIRS)
    ours = rectangles_overlap(corners_of_boxes(a), corners_of_boxes(b))
    theirs = np.array(
        [
            fcl.collide(_fcl_box(p), _fcl_box(q), fcl.CollisionRequest(), fcl.CollisionResult()) > 0
            for p, q in zip(a, b, strict=True)
        ]
    )
    assert 0.25 < theirs.mean() < 0.75  # both outcomes well represented
    np.testing.assert_array_equal(ours, theirs)


def test_convex_distance_matches_fcl_minimum_distance():
    rng = np.random.default_rng(15)
    a, b = _random_boxes(rng, NUM_PAIRS), _random_boxes(rng, NUM_PAIRS)
    b[:, :2] *= 3.0  # mostly apart
    corners_a, corners_b = corners_of_boxes(a), corners_of_boxes(b)
    ours = convex_distance(corners_a, corners_b)
    compiled = np.array([rectangle_distance(p, q) for p, q in zip(corners_a, corners_b, strict=True)])
    theirs = np.array(
        [
            fcl.distance(_fcl_box(p), _fcl_box(q), fcl.DistanceRequest(), fcl.DistanceResult())
            for p, q in zip(a, b, strict=True)
        ]
    )
    apart = theirs > 0
    assert apart.mean() > 0.5
    np.testing.assert_allclose(ours[apart], theirs[apart], atol=1e-6)
    assert (ours[~apart] == 0.0).all()
    np.testing.assert_allclose(compiled, ours, rtol=0, atol=1e-12)
