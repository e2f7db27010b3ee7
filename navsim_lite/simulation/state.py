"""The 11-entry ego state vector of NAVSIM's PDM simulator (``StateIndex``, pdm-score.md §1.2)."""

from __future__ import annotations

from enum import IntEnum

import numpy as np


class StateIndex(IntEnum):
    X = 0
    Y = 1
    HEADING = 2
    VELOCITY_X = 3  # rear axle, ego frame
    VELOCITY_Y = 4
    ACCELERATION_X = 5
    ACCELERATION_Y = 6
    STEERING_ANGLE = 7
    STEERING_RATE = 8
    ANGULAR_VELOCITY = 9
    ANGULAR_ACCELERATION = 10


NUM_STATES = len(StateIndex)
STATE_FIELDS = (
    "x",
    "y",
    "heading",
    "vx",
    "vy",
    "ax",
    "ay",
    "steering",
    "steering_rate",
    "yaw_rate",
    "yaw_accel",
)


def initial_state_array(rear_axle, velocity, acceleration) -> np.ndarray:
    """The initial simulator state ``(..., 11)`` from the rear-axle pose ``(..., 3)`` and the ego-frame
    rear-axle velocity and acceleration ``(..., 2)`` (one state, or one per leading index); steering,
    steering rate, yaw rate and yaw acceleration are 0, as NAVSIM builds it from the log's ego status."""
    rear_axle = np.asarray(rear_axle, dtype=np.float64)
    state = np.zeros((*rear_axle.shape[:-1], NUM_STATES), dtype=np.float64)
    state[..., StateIndex.X : StateIndex.HEADING + 1] = rear_axle
    state[..., StateIndex.VELOCITY_X : StateIndex.VELOCITY_Y + 1] = velocity
    state[..., StateIndex.ACCELERATION_X : StateIndex.ACCELERATION_Y + 1] = acceleration
    return state


def one_per_row(value, num_rows: int, row_shape: tuple[int, ...], dtype=np.float64) -> np.ndarray:
    """``value`` (one for every row, or one per row) as a C-contiguous array ``(num_rows, *row_shape)``
    (a copy: cheaper than a broadcast view for the few-row arrays of scoring one scene)."""
    out = np.empty((num_rows, *row_shape), dtype=dtype)
    out[...] = value
    return out
