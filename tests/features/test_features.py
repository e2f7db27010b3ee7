"""Feature builders: shapes and dtypes, the camera's layout, the LiDAR histogram's axes and the status
vector's order."""

from __future__ import annotations

import numpy as np
import pytest

from navsim_lite.agents.perception.features import (
    CameraFeatures,
    LidarBevFeatures,
    StatusFeatures,
    lidar_histogram,
    shared_feature_builders,
)
from navsim_lite.sensors import load_sensors, register_log
from tests.features.helpers import scene_objects
from tests.fixtures.roads import car, log_on_map, walkway_road_map


@pytest.fixture(scope="module")
def log():
    log = log_on_map(walkway_road_map(), (0.0, 0.0, 0.0), 0.0, scene_objects(), name="features-test")
    register_log(log)  # registered while the fixture holds it
    return log


@pytest.fixture(scope="module")
def agent_input(log):
    return log.scene(log.tokens()[0]).agent_input()


def test_shapes_and_dtypes(agent_input):
    features = {}
    for builder in shared_feature_builders():
        features.update(builder.compute_features(agent_input))
    assert {k: (v.shape, v.dtype) for k, v in features.items()} == {
        "camera": ((3, 64, 256), np.uint8),
        "lidar_bev": ((1, 64, 64), np.float32),
        "status": ((8,), np.float32),
    }
    assert [b.name for b in shared_feature_builders()] == ["camera_front", "lidar_bev", "status_transfuser"]
    assert all(b.version == 1 for b in shared_feature_builders())


def test_camera_is_the_current_frame_channel_first(agent_input):
    (frame,) = load_sensors(agent_input, history=[-1], camera=True, lidar=False)
    camera = CameraFeatures().compute_features(agent_input)["camera"]
    assert np.array_equal(camera, frame.camera.image.transpose(2, 0, 1))


def test_histogram_axes_range_and_clipping():
    points = np.array(
        [
            [10.5, 5.5, 1.0],  # ahead-left: row 32 + 10, column 32 + 5
            [10.5, 5.5, 0.1],  # ground: dropped
            [10.5, 5.5, 150.0],  # above 100 m: dropped
            [40.0, 0.0, 1.0],  # beyond the square: dropped
            *[[-31.5, -31.5, 1.0]] * 7,  # the rear-right corner cell, clipped at 5
        ]
    )
    bev = lidar_histogram(points)
    assert bev.shape == (1, 64, 64) and bev.dtype == np.float32
    assert bev[0, 42, 37] == np.float32(np.float16(0.2))  # 1/5 at float16 precision
    assert bev[0, 0, 0] == 1.0
    assert np.count_nonzero(bev) == 2


def test_lidar_sees_a_car_ahead_left():
    def bev(objects):
        log = log_on_map(walkway_road_map(), (0.0, 0.0, 0.0), 0.0, objects, name="lidar-test")
        register_log(log)
        return LidarBevFeatures().compute_features(log.scene(log.tokens()[0]).agent_input())["lidar_bev"][0]

    empty, with_car = bev([]), bev([car("left-car", 12.0, 6.0)])
    # the car's rear and right faces, x in [9.75, 14.25] and y in [5.05, 6.95]: rows 41.., columns 37..38
    car_cells = (slice(41, 47), slice(37, 39))
    assert with_car[car_cells].sum() > empty[car_cells].sum() + 1.0
    mirrored = (slice(41, 47), slice(25, 27))  # the same place on the right side
    assert with_car[mirrored].sum() == empty[mirrored].sum()


def test_status_is_command_velocity_acceleration(agent_input):
    status = StatusFeatures().compute_features(agent_input)["status"]
    current = agent_input.current
    assert np.array_equal(status[:4], current.driving_command.astype(np.float32))
    assert np.array_equal(status[4:6], current.velocity.astype(np.float32))
    assert np.array_equal(status[6:], current.acceleration.astype(np.float32))
