"""Plans to reference poses: NAVSIM's ``transform_trajectory`` + ``get_trajectory_as_array`` (pdm-score.md §1.1).

The plan (ego rear-axle frame, poses at t0 + k*interval, k = 1..N) is made absolute, prefixed with the
initial pose, interpolated linearly in time (heading unwrapped, then wrapped back) and sampled at
t0 + {0, 0.1, ..., 4.0} s, clipped to the plan's span so that a short plan holds its last pose. Times are
integer microseconds; the ``navsim-v1.1`` profile reproduces the official float-seconds -> ``int(t*1e6)``
conversions, which move nodes by up to ~1 us at realistic timestamps.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from navsim_lite.errors import InputError
from navsim_lite.geometry.se2 import wrap_angle_scalar
from navsim_lite.simulation.profiles import SimulationProfile, get_profile

NUM_REFERENCE_POSES = 41
REFERENCE_INTERVAL_S = 0.1
REFERENCE_HORIZON_S = 4.0


def validate_plans(plans, name: str = "plan") -> tuple[np.ndarray, np.ndarray, list[str | None]]:
    """Check a batch of plans ``(P, N, 3)``; return the array, a validity mask ``(P,)`` and a reason per plan.

    A wrong overall shape is an `InputError` (nothing can be scored); a plan with a NaN or inf value is
    marked invalid with its reason so that batch scoring can give it 0 and leave the others alone."""
    try:
        array = np.asarray(plans, dtype=np.float64)
    except (TypeError, ValueError) as error:
        raise InputError(f"{name}: not a numeric array of poses ({error})") from None
    if array.ndim == 2:
        array = array[None]
    if array.ndim != 3 or array.shape[-1] != 3 or array.shape[1] < 1:
        raise InputError(f"{name}: expected shape (P, N, 3) of (x, y, heading) poses, got {array.shape}")
    finite = np.isfinite(array)
    valid = finite.all(axis=(1, 2))
    reasons: list[str | None] = [None] * len(array)
    for index in np.flatnonzero(~valid):
        pose, field = np.argwhere(~finite[index])[0]
        value = float(array[index, pose, field])
        reasons[index] = f"{name} {index}: pose {pose} {('x', 'y', 'heading')[field]} is {value!r}"
    return array, valid, reasons


def _interpolate(node_us: np.ndarray, values: np.ndarray, sample_us: np.ndarray) -> np.ndarray:
    """scipy ``interp1d(kind='linear')`` arithmetic, ``slope * (t - t_lo) + y_lo``, per row: node times
    ``(P, M)`` (or ``(M,)``), values ``(P, M, 3)``, sample times ``(P, S)`` (or ``(S,)``). The heading
    column is unwrapped (``np.unwrap``'s arithmetic) before and wrapped after."""
    num = len(values)
    node = np.ascontiguousarray(
        np.broadcast_to(np.asarray(node_us, dtype=np.float64), (num, values.shape[1]))
    )
    sample = np.broadcast_to(np.asarray(sample_us, dtype=np.float64), (num, np.shape(sample_us)[-1]))
    return _interpolate_rows(node, np.ascontiguousarray(values), np.ascontiguousarray(sample))


@njit(cache=True)
def _interpolate_rows(node: np.ndarray, values: np.ndarray, sample: np.ndarray) -> np.ndarray:
    num, num_nodes, _ = values.shape
    out = np.empty((num, sample.shape[1], 3))
    unwrapped = np.empty((num_nodes, 3))
    for r in range(num):
        unwrapped[:] = values[r]
        correction = 0.0
        for j in range(1, num_nodes):
            jump = values[r, j, 2] - values[r, j - 1, 2]
            wrapped = wrap_angle_scalar(jump)
            if wrapped == -np.pi and jump > 0:
                wrapped = np.pi
            step = 0.0 if abs(jump) < np.pi else wrapped - jump
            correction = step if j == 1 else correction + step
            unwrapped[j, 2] = values[r, j, 2] + correction
        for t in range(sample.shape[1]):
            # searchsorted(side="left"): the number of nodes strictly before the sample time
            before = 0
            for j in range(num_nodes):
                before += node[r, j] < sample[r, t]
            hi = min(max(before, 1), num_nodes - 1)
            lo = hi - 1
            for c in range(3):
                slope = (unwrapped[hi, c] - unwrapped[lo, c]) / (node[r, hi] - node[r, lo])
                out[r, t, c] = slope * (sample[r, t] - node[r, lo]) + unwrapped[lo, c]
            out[r, t, 2] = wrap_angle_scalar(out[r, t, 2])
    return out


def _sample_times_us(timestamp_us, profile: SimulationProfile) -> np.ndarray:
    """``(..., 41)`` sample times for timestamps ``(...)``: t0 + {0, 0.1, ..., 4.0} s."""
    timestamp_us = np.asarray(timestamp_us, dtype=np.int64)
    if profile.microsecond_truncation:
        times_s = np.arange(0.0, REFERENCE_HORIZON_S + REFERENCE_INTERVAL_S, REFERENCE_INTERVAL_S)
        times_s = times_s + (timestamp_us * 1e-6)[..., None]
        return (times_s * 1e6).astype(np.int64)  # int() truncation, elementwise
    steps = np.arange(NUM_REFERENCE_POSES, dtype=np.int64) * int(round(REFERENCE_INTERVAL_S * 1e6))
    return timestamp_us[..., None] + steps


def _plan_node_times_us(timestamp_us, num_poses: int, interval_s: float, profile) -> np.ndarray:
    """``(..., N + 1)`` node times: t0, then NAVSIM's ``_get_fixed_timesteps`` (an ``np.arange`` from t0 in
    float seconds, filled as start + i * ((start + step) - start), plus one step) converted with int()."""
    timestamp_us = np.asarray(timestamp_us, dtype=np.int64)
    if profile.microsecond_truncation:
        start_s = (timestamp_us * 1e-6)[..., None]
        delta = (start_s + interval_s) - start_s
        steps = (start_s + np.arange(num_poses) * delta) + interval_s
        node = (steps * 1e6).astype(np.int64)
    else:
        node = timestamp_us[..., None] + np.arange(1, num_poses + 1) * int(round(interval_s * 1e6))
    return np.concatenate([timestamp_us[..., None], node], axis=-1)


def _absolute_poses(origin: np.ndarray, local: np.ndarray) -> np.ndarray:
    """nuPlan's ``relative_to_absolute_poses`` (SE(2) matrix composition, heading from atan2) of local poses
    ``(P, N, 3)`` in the frames of ``origin (3,)`` or one origin per row ``(P, 3)``."""
    origin = np.broadcast_to(np.asarray(origin, dtype=np.float64), (len(local), 3))
    x0, y0, h0 = (origin[:, i, None] for i in range(3))
    c0, s0 = np.cos(h0), np.sin(h0)
    cos_l, sin_l = np.cos(local[..., 2]), np.sin(local[..., 2])
    out = np.empty_like(local)
    out[..., 0] = c0 * local[..., 0] + -s0 * local[..., 1] + x0
    out[..., 1] = s0 * local[..., 0] + c0 * local[..., 1] + y0
    out[..., 2] = np.arctan2(s0 * cos_l + c0 * sin_l, c0 * cos_l + -s0 * sin_l)
    return out


def plan_to_reference(
    initial_pose, plan_local, interval_s: float, timestamp_us, profile="navsim-v1.1"
) -> np.ndarray:
    """Reference poses ``(P, 41, 3)`` (global rear axle) of plans ``(P, N, 3)`` in the initial rear-axle
    frame at t0 + k*interval_s (k = 1..N), prefixed with ``initial_pose (3,)``. ``initial_pose`` ``(P, 3)``
    and ``timestamp_us`` ``(P,)`` give one scene per row (batched scoring of many scenes)."""
    profile = get_profile(profile)
    plans = np.asarray(plan_local, dtype=np.float64)
    if plans.ndim == 2:
        plans = plans[None]
    if not interval_s > 0:
        raise InputError(f"plan interval must be positive, got {interval_s!r}")
    num_proposals, num_poses, _ = plans.shape
    origin = np.broadcast_to(np.asarray(initial_pose, dtype=np.float64), (num_proposals, 3))
    absolute = _absolute_poses(origin, plans)
    values = np.concatenate([origin[:, None], absolute], axis=1)
    stamps = np.broadcast_to(np.asarray(timestamp_us, dtype=np.int64), (num_proposals,))
    node_us = _plan_node_times_us(stamps, num_poses, interval_s, profile)
    sample_us = np.clip(_sample_times_us(stamps, profile), node_us[:, :1], node_us[:, -1:])
    return _interpolate(node_us, values, sample_us)


def global_poses_to_reference(poses_global, interval_s: float, timestamp_us: int, profile="navsim-v1.1"):
    """Reference poses ``(P, 41, 3)`` of global trajectories ``(P, M, 3)`` at t0 + k*interval_s (k = 0..M-1),
    e.g. the PDM-Closed trajectory (built with integer time points ``t0 + k*int(interval*1e6)``);
    ``timestamp_us`` is one t0 or one per row."""
    profile = get_profile(profile)
    poses = np.asarray(poses_global, dtype=np.float64)
    if poses.ndim == 2:
        poses = poses[None]
    if poses.ndim != 3 or poses.shape[-1] != 3 or poses.shape[1] < 2:
        raise InputError(f"reference trajectory: expected shape (P, M>=2, 3), got {poses.shape}")
    if not np.isfinite(poses).all():
        raise InputError("reference trajectory: contains NaN or inf poses")
    stamps = np.broadcast_to(np.asarray(timestamp_us, dtype=np.int64), (len(poses),))
    node_us = stamps[:, None] + np.arange(poses.shape[1], dtype=np.int64) * int(interval_s * 1e6)
    sample_us = np.clip(_sample_times_us(stamps, profile), node_us[:, :1], node_us[:, -1:])
    return _interpolate(node_us, poses, sample_us)
