"""Trajectory conversion, the LQR tracker and the bicycle model: frame invariance, heading wrap at +-pi,
short plans, a stopped ego and the two profiles."""

import numpy as np
import pytest

from navsim_lite.errors import InputError
from navsim_lite.geometry.se2 import absolute_to_relative, wrap_angle
from navsim_lite.simulation import (
    StateIndex,
    initial_state_array,
    plan_to_reference,
    simulate,
    validate_plans,
)

LANE_CHANGE = np.array([[5.0 * k, 3.5 * min(k, 6) / 6, 0.05 * (k < 6)] for k in range(1, 9)])


def _local_states(origin, plan, speed=10.0):
    reference = plan_to_reference(origin, plan[None], 0.5, 0)
    states = simulate(initial_state_array(origin, [speed, 0.0], [0.0, 0.0]), reference)
    local = absolute_to_relative(origin, states[0, :, :3])
    return reference, states, local


def test_plans_are_frame_invariant_including_heading_wrap_at_pi():
    _, _, local_a = _local_states(np.array([0.0, 0.0, 0.0]), LANE_CHANGE)
    reference, states, local_b = _local_states(np.array([120.0, -40.0, np.pi - 0.01]), LANE_CHANGE)
    assert np.abs(local_a - local_b).max() < 1e-9
    assert np.all(np.abs(states[0, :, StateIndex.HEADING]) <= np.pi)
    # the reference heading crosses +-pi without a 2*pi jump in the tracker's behaviour
    assert np.abs(np.diff(np.unwrap(reference[0, :, 2]))).max() < 0.1


def test_short_plan_is_held_at_its_last_pose():
    plan = LANE_CHANGE[:4]  # 2 s
    reference = plan_to_reference(np.zeros(3), plan[None], 0.5, 0)
    assert reference.shape == (1, 41, 3)
    assert np.allclose(reference[0, 20:], plan[-1])


def test_reference_starts_at_the_initial_pose_and_interpolates_linearly():
    origin = np.array([10.0, 5.0, 0.3])
    reference = plan_to_reference(origin, LANE_CHANGE[None], 0.5, 0)
    assert np.allclose(reference[0, 0], origin)
    assert np.allclose(absolute_to_relative(origin, reference[0, 5::5]), LANE_CHANGE, atol=1e-9)


def test_stopped_ego_with_a_stationary_plan_stays_put():
    states = simulate(initial_state_array([1.0, 2.0, 0.5], [0.0, 0.0], [0.0, 0.0]),
                      plan_to_reference([1.0, 2.0, 0.5], np.zeros((1, 8, 3)), 0.5, 0))  # fmt: skip
    assert np.abs(states[0, :, :3] - [1.0, 2.0, 0.5]).max() < 1e-9
    assert np.abs(states[0, :, StateIndex.VELOCITY_X]).max() < 1e-9


def test_a_plan_simulates_bit_identically_alone_and_in_any_batch():
    # The plans: arcs at various speeds and curvatures, some stopping; every subset must give the same bits.
    rng = np.random.default_rng(3)
    count = 1054
    speed = rng.uniform(0.0, 15.0, count)[:, None]
    speed[::7] = 0.0
    curvature = rng.uniform(-0.1, 0.1, count)[:, None]
    t = np.arange(1, 9)[None, :] * 0.5
    heading = curvature * speed * t
    plans = np.stack([speed * t * np.cos(heading / 2), speed * t * np.sin(heading / 2), heading], axis=-1)
    origin = np.array([30.0, -12.0, 2.5])
    initial = initial_state_array(origin, [6.0, 0.0], [0.5, 0.0])
    reference = plan_to_reference(origin, plans, 0.5, 1_000_000)
    together = simulate(initial, reference)
    for rows in ([0], [1, 2], list(range(69)), [count - 1]):
        assert np.array_equal(simulate(initial, reference[rows]), together[rows])


def test_simulated_state_invariants():
    _, states, _ = _local_states(np.zeros(3), LANE_CHANGE)
    assert np.all(states[0, :, StateIndex.VELOCITY_Y] == 0) and np.all(
        states[0, 1:, StateIndex.ACCELERATION_Y] == 0
    )
    assert np.abs(states[0, :, StateIndex.STEERING_ANGLE]).max() <= np.pi / 3
    yaw_rate = states[0, 1:, StateIndex.VELOCITY_X] * np.tan(states[0, 1:, StateIndex.STEERING_ANGLE]) / 3.089
    assert np.allclose(states[0, 1:, StateIndex.ANGULAR_VELOCITY], yaw_rate)


def test_corrected_profile_differs_only_slightly():
    origin = np.zeros(3)
    reference_v11 = plan_to_reference(origin, LANE_CHANGE[None], 0.5, 1_630_335_601_450_123, "navsim-v1.1")
    reference_fix = plan_to_reference(origin, LANE_CHANGE[None], 0.5, 1_630_335_601_450_123, "corrected")
    assert 0 < np.abs(reference_v11 - reference_fix).max() < 1e-4  # the microsecond truncation
    initial = initial_state_array(origin, [10.0, 0.0], [0.0, 0.0])
    v11 = simulate(initial, reference_fix, "navsim-v1.1")
    fixed = simulate(initial, reference_fix, "corrected")
    difference = np.abs(v11[0, :, :2] - fixed[0, :, :2]).max()
    assert 1e-6 < difference < 1.0  # the jerk penalty now smooths acceleration changes, not magnitudes
    with pytest.raises(InputError, match="unknown scorer profile"):
        simulate(initial, reference_fix, "navsim-v3")


def test_bad_plans_are_flagged_per_proposal():
    plans = np.stack([LANE_CHANGE, LANE_CHANGE, LANE_CHANGE])
    plans[1, 3, 2] = np.nan
    plans[2, 0, 0] = np.inf
    _, valid, reasons = validate_plans(plans)
    assert valid.tolist() == [True, False, False]
    assert "pose 3 heading is nan" in reasons[1] and "pose 0 x is inf" in reasons[2]
    with pytest.raises(InputError, match=r"expected shape \(P, N, 3\)"):
        validate_plans(np.zeros((2, 8, 2)))
    with pytest.raises(InputError, match="not a numeric array"):
        validate_plans([["a", "b", "c"]])


def test_wrap_angle_range():
    assert np.all(np.abs(wrap_angle(np.linspace(-20, 20, 1001))) <= np.pi)


def test_initial_states_of_many_scenes_equal_each_alone():
    rng = np.random.default_rng(4)
    poses, velocities, accelerations = (
        rng.normal(size=(5, 3)),
        rng.normal(size=(5, 2)),
        rng.normal(size=(5, 2)),
    )
    batched = initial_state_array(poses, velocities, accelerations)
    assert batched.shape == (5, 11)
    for i in range(5):
        assert np.array_equal(batched[i], initial_state_array(poses[i], velocities[i], accelerations[i]))
    assert np.array_equal(batched[2, :7], np.concatenate([poses[2], velocities[2], accelerations[2]]))
    assert not batched[:, 7:].any()
