import numpy as np
import pytest

from navsim_lite.geometry.boxes import convex_distance, convex_overlap, corners_of_boxes
from navsim_lite.geometry.polygons import distance_to_polygon, points_in_polygon
from navsim_lite.geometry.polylines import Path
from navsim_lite.scene import Polygon


def test_points_in_polygon_with_a_hole():
    square = Polygon(
        np.array([[0, 0], [10, 0], [10, 10], [0, 10]]), (np.array([[4, 4], [6, 4], [6, 6], [4, 6]]),)
    )
    inside = points_in_polygon(np.array([[1, 1], [5, 5], [11, 5], [9.9, 9.9]]), square)
    np.testing.assert_array_equal(inside, [True, False, False, True])
    np.testing.assert_allclose(distance_to_polygon(np.array([[1, 1], [13, 5]]), square), [0.0, 3.0])


def test_box_overlap_and_distance():
    a = corners_of_boxes(np.array([0.0, 0.0, 0.0, 4.0, 2.0]))
    b = corners_of_boxes(
        np.array(
            [[6.0, 0.0, 0.0, 4.0, 2.0], [3.0, 0.5, np.pi / 4, 2.0, 2.0], [0.0, 5.0, np.pi / 2, 2.0, 2.0]]
        )
    )
    np.testing.assert_array_equal(convex_overlap(a[None], b), [False, True, False])
    np.testing.assert_allclose(convex_distance(a[None], b), [2.0, 0.0, 3.0])


def test_polyline_project_interpolate_offset():
    line = Path.from_points(np.array([[0.0, 0.0], [10.0, 0.0], [10.0, 0.0], [10.0, 10.0]]))
    assert line.length == pytest.approx(20.0)
    np.testing.assert_allclose(
        line.interpolate(np.array([5.0, 15.0, 30.0]))[:, :2], [[5, 0], [10, 5], [10, 10]]
    )
    np.testing.assert_allclose(line.project(np.array([[3.0, -2.0], [12.0, 7.0]])), [3.0, 17.0])
    left = line.offset(1.0)
    np.testing.assert_allclose(left.poses[0, :2], [0.0, 1.0])
    np.testing.assert_allclose(left.poses[-1, :2], [9.0, 10.0])
