import numpy as np

from navsim_lite.planning import mpc
from navsim_lite.planning.forecasts import constant_velocity_forecast
from navsim_lite.planning.idm import rollout_proposals
from navsim_lite.planning.route import scene_route
from tests.fixtures.roads import block_road_log

TOKEN = "straight-000.0015"


def _refine(log, target=12.0, initial_accel=0.0):
    scene = log.scene(TOKEN)
    _, _, line = scene_route(scene)
    forecast = constant_velocity_forecast(scene)
    speed = float(scene.ego.vx[scene.current_index])
    rollout = rollout_proposals([line], np.array([target]), scene.current_pose, speed, forecast)
    initial = np.array([*scene.current_pose, speed, 0.0])
    result = mpc.refine(
        line,
        initial,
        initial_accel,
        rollout.poses[0, :41],
        rollout.speed[0, :41],
        target,
        forecast.boxes[:41],
        mpc.drivable_test(scene),
    )
    return scene, forecast, result


def _check_comfort_bounds(result):
    accel = np.diff(result.speed) / mpc.DT
    assert accel.min() >= mpc.ACCEL_BOUNDS[0] - 1e-6 and accel.max() <= mpc.ACCEL_BOUNDS[1] + 1e-6
    assert np.abs(np.diff(accel[:-1]) / mpc.DT).max() <= mpc.JERK_BOUND + 1e-6
    yaw_rate = np.diff(np.unwrap(result.poses[:, 2])) / mpc.DT
    assert np.abs(yaw_rate).max() <= mpc.YAW_RATE_BOUND + 1e-6


def test_free_road_accelerates_within_comfort_bounds():
    _, _, result = _refine(block_road_log(ego_speed=6.0))
    assert result.success
    _check_comfort_bounds(result)
    assert result.speed[-1] > 9.0
    np.testing.assert_allclose(result.poses[:, 1], 0.0, atol=0.05)  # stays on the centreline


def test_slow_leader_is_followed_with_a_gap_and_an_infeasible_start_accel_is_clipped():
    log = block_road_log(ego_speed=10.0, objects=[dict(x=45.0, y=0.0, speed=4.0)])
    scene, forecast, result = _refine(log, initial_accel=-9.0)
    assert result.success
    _check_comfort_bounds(result)
    front = result.poses[:, 0] + scene.vehicle.front_length
    lead_rear = forecast.boxes[:41, 0, 0] - 4.5 / 2
    assert (lead_rear - front).min() > 0.5


def test_solver_failure_falls_back_to_the_proposal(monkeypatch):
    log = block_road_log(ego_speed=6.0)
    problem = mpc._problem(log.vehicle, mpc.MPCWeights())
    monkeypatch.setattr(problem, "solve", lambda values, gx, gu: (gx, False))
    _, _, result = _refine(log)
    assert not result.success
    assert result.poses.shape == (41, 3)


def test_mpc_planner_is_counted_and_stays_comfortable_and_collision_free():
    from navsim_lite.cache.scene import scoring_scene_from_scene
    from navsim_lite.geometry.se2 import absolute_to_relative
    from navsim_lite.planning.pdm_closed import plan_scene
    from navsim_lite.scoring import score_plans

    log = block_road_log(ego_speed=10.0, objects=[dict(x=60.0, y=0.0, speed=5.0)])
    scene = log.scene(TOKEN)
    before = dict(mpc.OUTCOME_COUNTS)
    plan = mpc.plan_mpc_scene(scene)
    assert plan.poses.shape == (40, 3) and plan.outcome in mpc.OUTCOMES
    assert sum(mpc.OUTCOME_COUNTS.values()) == sum(before.values()) + 1
    if plan.outcome != "failed":
        assert plan.refined_score is not None
    # Scored against the logged future like any agent: comfort holds after the scorer's LQR tracking.
    reference = plan_scene(scene).trajectory
    local = absolute_to_relative(scene.current_pose, plan.poses)
    result = score_plans(scoring_scene_from_scene(scene), local[None], 0.1, reference)
    assert result.comfort[0] == 1.0 and result.no_at_fault_collisions[0] == 1.0


def test_a_lead_that_brakes_after_the_current_frame_fails_pdm_closed_but_not_the_mpc():
    from navsim_lite.cache.metric_cache import build_entry
    from navsim_lite.geometry.se2 import absolute_to_relative
    from navsim_lite.planning.pdm_closed import plan_pdm_closed

    log = block_road_log(ego_speed=10.0, objects=[dict(x=30.0, y=0.0, speed=8.0)])
    t = np.arange(log.num_ticks) * 0.1
    braking = np.clip(t - 1.5, 0.0, 8.0)  # 8 m/s until the token's frame (1.5 s), then -1 m/s^2 to a stop
    log.tracks.x[:, 0] = 30.0 + 8.0 * np.minimum(t, 1.5) + 8.0 * braking - 0.5 * braking**2
    log.tracks.vx[:, 0] = 8.0 - braking
    scene = log.scene(TOKEN)
    entry = build_entry(scene)
    scores = {}
    for name, poses in (("pdm_closed", plan_pdm_closed(scene)[:40]), ("mpc", mpc.plan_pdm_closed_mpc(scene))):
        result = entry.score(absolute_to_relative(scene.current_pose, poses)[None], 0.1)
        scores[name] = (float(result.time_to_collision_within_bound[0]), float(result.score[0]))
    assert scores["pdm_closed"][0] == 0.0  # its IDM trusts the constant-velocity forecast
    assert scores["mpc"][0] == 1.0 and scores["mpc"][1] > scores["pdm_closed"][1]
