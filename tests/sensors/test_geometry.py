"""Geometry of the rendered sensors: where a box shows up, where the ground is, what is never seen."""

from __future__ import annotations

import numpy as np
import pytest

from navsim_lite.scene import TrackType
from navsim_lite.sensors import SensorRenderer, Surface, attach_calibration
from navsim_lite.sensors.world import EDGE_INSET_M
from tests.fixtures.roads import at_pose, car, log_on_map, moved_map, walkway_road_map

EGO_LOCAL = (0.0, -1.75)  # the ego starts in the right lane of the straight road
BOX_GAP_M = 20.0  # rear face of the car ahead, metres ahead of the ego's rear axle
CAR = {"length": 4.5, "width": 1.9, "height": 1.5}
POSES = {"origin": (0.0, 0.0, 0.0), "utm_like_rotated": (512_345.6, 4_181_234.5, 0.7)}


def _scene(pose, with_car=True, seed=7, extra=()):
    """The straight road moved to ``pose``, the ego at its start, a car 20 m ahead in the same lane."""
    ego_x, ego_y = at_pose(pose, *EGO_LOCAL)
    objects = list(extra)
    if with_car:
        cx, cy = at_pose(pose, EGO_LOCAL[0] + BOX_GAP_M + CAR["length"] / 2, EGO_LOCAL[1])
        objects.append(car("lead", cx, cy, pose[2], **CAR))
    log = log_on_map(
        moved_map(walkway_road_map(), pose), ego_start=(ego_x, ego_y, pose[2]), objects=objects, seed=seed
    )
    log.validate()
    return log


def _project(calibration: dict, points_ego: np.ndarray) -> np.ndarray:
    """Pixel (u, v) of ego-frame points with the calibration stored in the log metadata."""
    camera = calibration["camera_front"]
    sensor2ego = np.array(camera["sensor2ego"])
    k = np.array(camera["intrinsics"])
    homogeneous = np.column_stack([points_ego, np.ones(len(points_ego))])
    in_camera = (np.linalg.inv(sensor2ego) @ homogeneous.T)[:3]
    uvw = k @ in_camera
    return (uvw[:2] / uvw[2]).T


@pytest.fixture(scope="module", params=sorted(POSES))
def rendered(request):
    log = _scene(POSES[request.param])
    rig = attach_calibration(log)
    return log, rig, SensorRenderer(log).render(0)


def test_box_ahead_appears_at_the_projected_column_and_row(rendered):
    log, rig, frame = rendered
    calibration = log.metadata.extra["sensors"]
    labels, depth = frame.camera.labels, frame.camera.depth
    half = CAR["width"] / 2
    face = np.array(
        [
            [BOX_GAP_M, 0.0, 0.7],
            [BOX_GAP_M, half, 0.7],
            [BOX_GAP_M, -half, 0.7],
            [BOX_GAP_M, 0.0, CAR["height"]],
        ]
    )
    (u, v), (u_left, _), (u_right, _), (_, v_top) = _project(calibration, face)
    col, row = int(u), int(v)
    assert labels[row, col] == Surface.VEHICLE
    assert depth[row, col] == pytest.approx(BOX_GAP_M - rig.camera.x, abs=0.02)
    # The box spans exactly its projected columns and ends at its projected top row.
    assert (
        labels[row, int(u_left) + 1] == Surface.VEHICLE and labels[row, int(u_right) - 1] == Surface.VEHICLE
    )
    assert (
        labels[row, int(u_left) - 2] != Surface.VEHICLE and labels[row, int(u_right) + 2] != Surface.VEHICLE
    )
    assert labels[int(v_top) + 1, col] == Surface.VEHICLE and labels[int(v_top) - 2, col] != Surface.VEHICLE


def test_box_ahead_returns_lidar_points_at_its_distance(rendered):
    log, rig, frame = rendered
    xyz = frame.lidar.xyz
    on_face = (
        (np.abs(xyz[:, 1]) < 0.8) & (xyz[:, 2] > 0.3) & (xyz[:, 2] < 1.3) & (xyz[:, 0] < BOX_GAP_M + 1.0)
    )
    assert on_face.sum() >= 20
    tolerance = 5 * rig.lidar.range_noise_m + 0.01
    assert np.abs(xyz[on_face, 0] - BOX_GAP_M).max() < tolerance
    # Nothing between the ego and the box above the road.
    between = (
        (np.abs(xyz[:, 1]) < 0.8) & (xyz[:, 2] > 0.3) & (xyz[:, 0] > 5.0) & (xyz[:, 0] < BOX_GAP_M - 0.5)
    )
    assert not between.any()


def test_ground_returns_at_road_and_walkway_height(rendered):
    _, rig, frame = rendered
    xyz = frame.lidar.xyz
    ahead = (xyz[:, 0] > 6.0) & (xyz[:, 0] < 15.0)
    road = ahead & (xyz[:, 1] > -1.5) & (xyz[:, 1] < 5.0)  # road spans y in [-1.75, 5.25] of the ego frame
    walkway = ahead & (xyz[:, 1] > 5.6) & (xyz[:, 1] < 8.0)
    assert road.sum() > 50 and walkway.sum() > 20
    tolerance = 5 * rig.lidar.range_noise_m
    assert np.abs(xyz[road, 2] - 0.0).max() < tolerance + 0.01  # markings are painted 1 cm high
    assert np.abs(xyz[walkway, 2] - 0.15).max() < tolerance


def test_no_point_inside_the_ego_box_even_with_overlapping_objects():
    pose = POSES["origin"]
    ego_x, ego_y = at_pose(pose, *EGO_LOCAL)
    overlapping = [
        ("ego-copy", TrackType.EGO, ego_x + 1.46, ego_y, 0.0, 5.2, 2.3, 1.8),  # an importer's copy of the ego
        car("touching", ego_x + 5.5, ego_y),  # its rear 1.25 m pokes into the ego's front
    ]
    log = _scene(pose, with_car=False, extra=overlapping)
    frame = SensorRenderer(log).render(0)
    xyz = frame.lidar.xyz
    v = log.vehicle
    inside = (
        (xyz[:, 0] <= v.front_length) & (xyz[:, 0] >= -v.rear_length) & (np.abs(xyz[:, 1]) <= v.half_width)
    )
    assert not (inside & (xyz[:, 2] <= v.height)).any()
    # The touching car is seen where it sticks out of the ego box.
    assert (
        (xyz[:, 0] > v.front_length) & (xyz[:, 0] < 8.0) & (np.abs(xyz[:, 1]) < 0.9) & (xyz[:, 2] > 0.3)
    ).sum() > 5


def test_lane_markings_visible_solid_and_dashed():
    log = _scene(POSES["origin"], with_car=False)
    attach_calibration(log)
    labels = SensorRenderer(log).render(0, lidar=False).camera.labels
    calibration = log.metadata.extra["sensors"]

    def marked_rows(y, x_near, x_far):
        """For each image row the line crosses between ``x_near`` and ``x_far``: is a marking within
        2 px of where the line projects?"""
        xs = np.linspace(x_near, x_far, 400)
        uv = _project(calibration, np.column_stack([xs, np.full(len(xs), y), np.full(len(xs), 0.01)]))
        rows = np.unique(uv[:, 1].astype(int))
        cols = np.interp(rows + 0.5, uv[::-1, 1], uv[::-1, 0]).astype(int)
        return np.array(
            [
                (labels[r, c - 2 : c + 3] == Surface.LANE_MARKING).any()
                for r, c in zip(rows, cols, strict=True)
            ]
        )

    # The road edge (y = -3.5) has its line painted EDGE_INSET_M inside, clear of the curb.
    solid = marked_rows(-1.75 + EDGE_INSET_M, 7.0, 15.0)  # thinner than a pixel further away
    assert len(solid) >= 8 and solid.mean() >= 0.9
    dashed = marked_rows(1.75, 7.0, 25.0)  # between the two lanes (y = 0): 3 m dashes, 6 m gaps
    assert dashed.any() and not dashed.all()
    assert not marked_rows(-1.75 + EDGE_INSET_M + 0.6, 7.0, 25.0).any()  # and no paint beside the line
    assert (labels[:20] == Surface.SKY).any()  # sky above the horizon
