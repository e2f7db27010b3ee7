import numpy as np
import pytest

from navsim_lite.errors import InputError
from navsim_lite.planning.pdm_closed import plan_pdm_closed, plan_scene
from navsim_lite.scene import TrackType
from tests.fixtures.roads import block_road_log

TOKEN = "straight-000.0015"


def test_free_road_picks_the_fastest_centreline_proposal():
    scene = block_road_log(ego_speed=8.0).scene(TOKEN)
    plan = plan_scene(scene, "navsim-v1.1")
    assert plan.scores.shape == (15,) and plan.trajectory.shape == (51, 3)
    assert plan.chosen == 4  # centreline, 1.0 x speed limit: most progress, ties go to the centreline
    np.testing.assert_allclose(plan.trajectory, plan.rollout.poses[4])
    poses = plan_pdm_closed(scene)
    assert poses.shape == (50, 3)
    assert poses[-1, 0] - scene.current_pose[0] > 45.0  # ~5 s at 8-12 m/s


def test_blocked_lane_is_avoided_or_stopped_for():
    # A parked car 25 m ahead in the ego lane and traffic in the left lane: every proposal that keeps
    # speed collides, so the chosen one must not.
    log = block_road_log(ego_speed=8.0, objects=[dict(x=45.0, y=0.0, speed=0.0)])
    plan = plan_scene(log.scene(TOKEN))
    front = plan.trajectory[:41, 0] + log.vehicle.front_length
    assert (front < 45.0 - 4.5 / 2).all()
    assert plan.scores[plan.chosen] > 0.0


def test_corrected_profile_brakes_before_a_close_obstacle_and_navsim_does_not():
    objects = [dict(x=20.6, y=1.75, speed=0.0, type=TrackType.BARRIER, length=1.0, width=8.0)]
    log = block_road_log(ego_speed=4.0, ego_start_x=5.0, objects=objects)
    log.ego.x[:] = 15.0 + 4.0 * (np.arange(log.num_ticks) - 15) * 0.1  # at x = 15 m, 4 m/s, at the token
    scene = log.scene(TOKEN)
    navsim = plan_scene(scene, "navsim-v1.1")
    corrected = plan_scene(scene, "corrected")
    assert not navsim.braked
    assert corrected.braked
    step = np.linalg.norm(np.diff(corrected.trajectory[:, :2], axis=0), axis=1)
    assert (np.diff(step) <= 1e-9).all() and step[-1] == pytest.approx(0.0)


def test_unknown_profile_is_a_clear_error():
    with pytest.raises(InputError, match="unknown scorer profile"):
        plan_scene(block_road_log().scene(TOKEN), "v3")
