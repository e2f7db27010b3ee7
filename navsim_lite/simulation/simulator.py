"""The simulation loop: 40 steps of LQR tracking and bicycle propagation (pdm-score.md §1.3)."""

from __future__ import annotations

import numpy as np
from numba import njit

from navsim_lite.errors import InputError
from navsim_lite.scene.vehicle import PACIFICA, VehicleParameters
from navsim_lite.simulation.bicycle import propagate
from navsim_lite.simulation.lqr import (
    DISCRETIZATION_TIME_S,
    TRACKING_HORIZON,
    fit_reference_profiles,
    tracker_command,
)
from navsim_lite.simulation.profiles import get_profile
from navsim_lite.simulation.state import NUM_STATES, StateIndex, one_per_row

# NAVSIM propagates with a TimeDuration of int(0.1 * 1e6) us, read back as us * 1e-6 s.
_NAVSIM_STEP_S = int(DISCRETIZATION_TIME_S * 1e6) * 1e-6
_X, _Y, _HEADING = StateIndex.X.value, StateIndex.Y.value, StateIndex.HEADING.value
_VELOCITY_X, _STEERING_ANGLE = StateIndex.VELOCITY_X.value, StateIndex.STEERING_ANGLE.value


@njit(cache=True)
def _rollout(reference, velocity, curvature, initial, step_s, wheel_base, out):
    """Simulate every proposal independently (one at a time, so a proposal's bits never depend on the
    batch) into ``out`` ``(P, T, 11)``."""
    speeds = np.empty(TRACKING_HORIZON)
    for i in range(reference.shape[0]):
        states = out[i]
        states[0] = initial[i]
        for step in range(reference.shape[1] - 1):
            state = states[step]
            accel, steering_rate = tracker_command(
                state[_X], state[_Y], state[_HEADING], state[_VELOCITY_X], state[_STEERING_ANGLE], step,
                reference[i], velocity[i], curvature[i], wheel_base, speeds,
            )  # fmt: skip
            propagate(state, accel, steering_rate, step_s, wheel_base, states[step + 1])


def simulate(
    initial_state, reference, profile="navsim-v1.1", vehicle: VehicleParameters = PACIFICA
) -> np.ndarray:
    """Track reference poses ``(P, T, 3)`` (T = 41) from ``initial_state`` ``(11,)`` or ``(P, 11)``.

    Returns the simulated states ``(P, T, 11)``; row 0 is the initial state itself."""
    profile = get_profile(profile)
    reference = np.asarray(reference, dtype=np.float64)
    if reference.ndim == 2:
        reference = reference[None]
    if reference.ndim != 3 or reference.shape[-1] < 3 or reference.shape[1] < 3:
        raise InputError(f"reference: expected shape (P, T>=3, 3), got {reference.shape}")
    reference = np.ascontiguousarray(reference[..., :3])
    num_proposals, num_steps, _ = reference.shape
    initial = np.asarray(initial_state, dtype=np.float64)
    if initial.shape[-1] != NUM_STATES:
        raise InputError(f"initial_state: expected {NUM_STATES} entries, got shape {initial.shape}")
    initial = one_per_row(initial.reshape(-1, NUM_STATES), num_proposals, (NUM_STATES,))

    velocity, curvature = fit_reference_profiles(reference, profile)
    step_s = _NAVSIM_STEP_S if profile.microsecond_truncation else DISCRETIZATION_TIME_S
    out = np.empty((num_proposals, num_steps, NUM_STATES), dtype=np.float64)
    _rollout(reference, velocity, curvature, initial, step_s, float(vehicle.wheel_base), out)
    return out
