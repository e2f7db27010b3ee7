"""Kinematic bicycle model with first-order command filters (pdm-score.md §1.5, nuPlan defaults)."""

from __future__ import annotations

import numpy as np
from numba import njit

from navsim_lite.geometry.se2 import wrap_angle_scalar
from navsim_lite.simulation.state import StateIndex

MAX_STEERING_ANGLE = np.pi / 3
ACCEL_TIME_CONSTANT_S = 0.2
STEERING_TIME_CONSTANT_S = 0.05

_X, _Y, _HEADING = StateIndex.X.value, StateIndex.Y.value, StateIndex.HEADING.value
_VELOCITY_X, _VELOCITY_Y = StateIndex.VELOCITY_X.value, StateIndex.VELOCITY_Y.value
_ACCELERATION_X, _ACCELERATION_Y = StateIndex.ACCELERATION_X.value, StateIndex.ACCELERATION_Y.value
_STEERING_ANGLE, _STEERING_RATE = StateIndex.STEERING_ANGLE.value, StateIndex.STEERING_RATE.value
_ANGULAR_VELOCITY = StateIndex.ANGULAR_VELOCITY.value
_ANGULAR_ACCELERATION = StateIndex.ANGULAR_ACCELERATION.value


@njit(cache=True)
def propagate(state, accel_command, steering_rate_command, dt, wheel_base, out):
    """One explicit-Euler step of the state ``(11,)`` into ``out`` ``(11,)``. The filtered acceleration
    drives the speed; position and yaw use the *old* speed, heading and steering angle; lateral velocity
    and acceleration are always 0."""
    accel = state[_ACCELERATION_X]
    steering = state[_STEERING_ANGLE]
    speed = state[_VELOCITY_X]
    heading = state[_HEADING]
    new_accel = dt / (dt + ACCEL_TIME_CONSTANT_S) * (accel_command - accel) + accel
    # ideal = dt * steering_rate_command + steering; filtered = gain * (ideal - steering) + steering
    ideal = dt * steering_rate_command + steering
    filtered = dt / (dt + STEERING_TIME_CONSTANT_S) * (ideal - steering) + steering
    new_steering_rate = (filtered - steering) / dt
    out[_X] = state[_X] + speed * np.cos(heading) * dt
    out[_Y] = state[_Y] + speed * np.sin(heading) * dt
    out[_HEADING] = wrap_angle_scalar(heading + speed * np.tan(steering) / wheel_base * dt)
    new_speed = speed + new_accel * dt
    out[_VELOCITY_X] = new_speed
    out[_VELOCITY_Y] = 0.0
    out[_ACCELERATION_X] = new_accel
    out[_ACCELERATION_Y] = 0.0
    new_steering = min(max(steering + new_steering_rate * dt, -MAX_STEERING_ANGLE), MAX_STEERING_ANGLE)
    out[_STEERING_ANGLE] = new_steering
    out[_STEERING_RATE] = new_steering_rate
    yaw_rate = new_speed * np.tan(new_steering) / wheel_base
    out[_ANGULAR_VELOCITY] = yaw_rate
    out[_ANGULAR_ACCELERATION] = (yaw_rate - state[_ANGULAR_VELOCITY]) / dt
