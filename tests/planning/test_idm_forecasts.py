import numpy as np
import pytest

from navsim_lite.planning.forecasts import constant_velocity_forecast
from navsim_lite.planning.idm import IDMParameters, idm_acceleration, rollout_proposals
from navsim_lite.planning.route import scene_route
from navsim_lite.scene import TrackType
from tests.fixtures.roads import block_road_log

TOKEN = "straight-000.0015"
SPEEDS = np.array([0.2, 0.4, 0.6, 0.8, 1.0]) * 12.0


def _rollout(log, phantom=True, offsets=(-1.0, 1.0)):
    scene = log.scene(TOKEN)
    _, _, line = scene_route(scene)
    paths = [line] + [line.offset(o) for o in offsets]
    forecast = constant_velocity_forecast(scene)
    speed = float(scene.ego.vx[scene.current_index])
    return rollout_proposals(paths, SPEEDS, scene.current_pose, speed, forecast, phantom_first_leader=phantom)


def test_idm_acceleration_matches_the_formula_and_clips():
    params = IDMParameters()
    accel = idm_acceleration(np.array([5.0]), np.array([30.0]), np.array([5.0]), np.array([10.0]), params)
    expected = 1.5 * (1 - 0.5**10 - ((1 + 5 * 1.5) / 30.0) ** 2)
    assert accel[0] == pytest.approx(expected)
    assert (
        idm_acceleration(np.array([10.0]), np.array([1.0]), np.array([0.0]), np.array([10.0]), params)[0]
        == -3.0
    )


def test_free_road_proposals_approach_their_target_speed_path_major():
    rollout = _rollout(block_road_log(ego_speed=6.0), phantom=False)
    assert rollout.poses.shape == (15, 51, 3)
    np.testing.assert_array_equal(rollout.path_index, np.repeat([0, 1, 2], 5))
    np.testing.assert_allclose(rollout.target_speed, np.tile(SPEEDS, 3))
    fast = rollout.speed[4]
    assert fast[-1] > 11.0 and fast.max() <= 12.0 + 1e-9
    assert rollout.speed[0, -1] == pytest.approx(SPEEDS[0], abs=0.3)  # slowest brakes down to 2.4 m/s
    # Offset paths run 1 m left / right of the centreline.
    np.testing.assert_allclose(rollout.poses[5:10, :, 1], -1.0)
    np.testing.assert_allclose(rollout.poses[10:, :, 1], 1.0)


def test_navsim_profile_first_step_brakes_for_the_phantom_leader():
    log = block_road_log(ego_speed=6.0)
    phantom = _rollout(log, phantom=True)
    fixed = _rollout(log, phantom=False)
    # Gap clamped to 1 m in front of a stopped phantom: -3 m/s^2 for one step.
    np.testing.assert_allclose(phantom.speed[:, 1], 6.0 - 0.3)
    assert (fixed.speed[4, 1] > 6.0) and (fixed.speed[0, 1] < 6.0)  # real IDM: fast accelerates, slow brakes
    np.testing.assert_allclose(
        phantom.speed[:, 2:3] - phantom.speed[:, 1:2], fixed.speed[:, 2:3] - fixed.speed[:, 1:2], atol=0.2
    )


def test_stopped_car_ahead_stops_every_proposal_behind_it():
    log = block_road_log(ego_speed=8.0, objects=[dict(x=45.0, y=0.0, speed=0.0)])
    rollout = _rollout(log, offsets=())
    stop_rear = 45.0 - 4.5 / 2
    ego_front = rollout.poses[:, :, 0] + 4.049
    assert (ego_front < stop_rear).all()
    assert (rollout.speed[:, -1] < 2.5).all() and (rollout.speed[:, -1] < rollout.speed[:, 30]).all()


def test_forecast_uses_the_current_frame_only():
    log = block_road_log(
        objects=[
            dict(x=40.0, y=0.0, speed=4.0),
            dict(x=300.0, y=0.0, speed=0.0),  # beyond 100 m
            dict(x=6.0, y=0.0, speed=8.0),  # overlaps the ego at the current frame (rear axle at 17 m)
            dict(x=30.0, y=5.0, speed=0.0, type=TrackType.TRAFFIC_CONE, length=0.5, width=0.5),
        ]
    )
    # The first object brakes hard after the current frame: the forecast must not know.
    log.tracks.x[16:, 0] = log.tracks.x[15, 0]
    scene = log.scene(TOKEN)
    forecast = constant_velocity_forecast(scene)
    assert forecast.tokens.tolist() == ["obj0", "obj3"]
    x0 = log.tracks.x[15, 0]
    # Held for 0.2 s: steps 2k and 2k+1 share the forecast at 0.2 k s.
    np.testing.assert_allclose(forecast.boxes[:4, 0, 0], [x0, x0, x0 + 0.8, x0 + 0.8])
    np.testing.assert_allclose(forecast.boxes[50, 0, 0], x0 + 4.0 * 5.0)
    np.testing.assert_allclose(forecast.boxes[:, 1, 0], 30.0)  # static objects stay


def test_forecast_flips_the_heading_of_objects_moving_backwards():
    log = block_road_log(objects=[dict(x=60.0, y=3.5, speed=-5.0)])
    forecast = constant_velocity_forecast(log.scene(TOKEN))
    assert forecast.boxes[0, 0, 2] == pytest.approx(np.pi)
    assert forecast.boxes[10, 0, 0] < forecast.boxes[0, 0, 0]


def test_red_on_route_connector_stops_the_proposals_green_does_not():
    from navsim_lite.planning.forecasts import red_light_stops
    from navsim_lite.scene import TrafficLightStatus

    for signal, stops in ((TrafficLightStatus.RED, True), (TrafficLightStatus.GREEN, False)):
        log = block_road_log(ego_speed=8.0, signal_at=1, signal=signal)
        scene = log.scene(TOKEN)
        route, _, line = scene_route(scene)
        boxes = red_light_stops(scene, route.lane_ids)
        assert len(boxes) == (2 if stops else 0)  # both connectors of the approach are on the route
        forecast = constant_velocity_forecast(scene)
        rollout = rollout_proposals([line], SPEEDS, scene.current_pose, 8.0, forecast, stop_boxes=boxes)
        front = rollout.poses[:, :, 0] + log.vehicle.front_length
        assert (front.max() < 50.0) == stops
