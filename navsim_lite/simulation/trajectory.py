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
from navsim_lite.simulation.profiles import get_profile
from navsim_lite.simulation.state import one_per_row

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
    for index in () if valid.all() else np.flatnonzero(~valid):
        pose, field = np.argwhere(~finite[index])[0]
        value = float(array[index, pose, field])
        reasons[index] = f"{name} {index}: pose {pose} {('x', 'y', 'heading')[field]} is {value!r}"
    return array, valid, reasons


# NAVSIM's sample offsets in float seconds (an ``np.arange``), and the exact step of the corrected profile
_SAMPLE_OFFSETS_S = np.arange(0.0, REFERENCE_HORIZON_S + REFERENCE_INTERVAL_S, REFERENCE_INTERVAL_S)
_SAMPLE_STEP_US = int(round(REFERENCE_INTERVAL_S * 1e6))


@njit(cache=True)
def _resample(node_us: np.ndarray, values: np.ndarray, stamps: np.ndarray, truncation: bool) -> np.ndarray:
    """``(P, 41, 3)`` poses at the sample times of each row's timestamp ``stamps (P,)`` (`_sample_time_us`),
    clipped to the row's node times ``node_us (P, M)`` (integer microseconds) and interpolated linearly in
    the node values ``(P, M, 3)``: scipy ``interp1d(kind='linear')`` arithmetic, ``slope * (t - t_lo) +
    y_lo``, on the times as float64. The heading column is unwrapped (``np.unwrap``'s arithmetic) before
    and wrapped after."""
    num, num_nodes, _ = values.shape
    out = np.empty((num, NUM_REFERENCE_POSES, 3))
    unwrapped = np.empty((num_nodes, 3))
    node = np.empty(num_nodes)
    for r in range(num):
        for j in range(num_nodes):
            node[j] = float(node_us[r, j])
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
        for t in range(NUM_REFERENCE_POSES):
            clipped = min(max(_sample_time_us(stamps[r], t, truncation), node_us[r, 0]), node_us[r, -1])
            sample = float(clipped)
            # searchsorted(side="left"): the number of nodes strictly before the sample time
            before = 0
            for j in range(num_nodes):
                before += node[j] < sample
            hi = min(max(before, 1), num_nodes - 1)
            lo = hi - 1
            for c in range(3):
                slope = (unwrapped[hi, c] - unwrapped[lo, c]) / (node[hi] - node[lo])
                out[r, t, c] = slope * (sample - node[lo]) + unwrapped[lo, c]
            out[r, t, 2] = wrap_angle_scalar(out[r, t, 2])
    return out


@njit(cache=True)
def _sample_time_us(timestamp_us: int, k: int, truncation: bool) -> int:
    """Sample ``k`` of t0 + {0, 0.1, ..., 4.0} s; with truncation as NAVSIM converts it: the float offset
    plus t0 in seconds, times 1e6, truncated (int())."""
    if truncation:
        return int((_SAMPLE_OFFSETS_S[k] + timestamp_us * 1e-6) * 1e6)
    return timestamp_us + k * _SAMPLE_STEP_US


@njit(cache=True)
def _plan_node_times_us(
    stamps: np.ndarray, num_poses: int, interval_s: float, step_us: int, truncation: bool
):
    """``(P, N + 1)`` node times of plans at ``stamps (P,)``: t0, then NAVSIM's ``_get_fixed_timesteps`` (an
    ``np.arange`` from t0 in float seconds, filled as start + i * ((start + step) - start), plus one step)
    converted with int(); without truncation t0 + k * ``step_us``."""
    node = np.empty((len(stamps), num_poses + 1), dtype=np.int64)
    for r in range(len(stamps)):
        node[r, 0] = stamps[r]
        start_s = stamps[r] * 1e-6
        delta = (start_s + interval_s) - start_s
        for i in range(num_poses):
            if truncation:
                node[r, i + 1] = int(((start_s + i * delta) + interval_s) * 1e6)
            else:
                node[r, i + 1] = stamps[r] + (i + 1) * step_us
    return node


def _absolute_nodes(origin: np.ndarray, local: np.ndarray) -> np.ndarray:
    """The interpolation nodes ``(P, N + 1, 3)`` of local poses ``(P, N, 3)`` in the frames of one origin per
    row ``(P, 3)``: the origin, then nuPlan's ``relative_to_absolute_poses`` of the poses (SE(2) matrix
    composition, heading from atan2; the trigonometry in numpy, the arithmetic compiled)."""
    h0 = origin[:, 2, None]
    out, sine, cosine = _compose(
        origin, np.cos(h0), np.sin(h0), local, np.cos(local[..., 2]), np.sin(local[..., 2])
    )
    out[:, 1:, 2] = np.arctan2(sine, cosine)
    return out


@njit(cache=True)
def _compose(origin, c0, s0, local, cos_l, sin_l):
    """`_absolute_nodes` without its arctan2: the nodes (headings of the poses left unset) and the arctan2
    arguments ``(P, N)``, in the operations of the matrix product."""
    num, num_poses, _ = local.shape
    out = np.empty((num, num_poses + 1, 3))
    sine = np.empty((num, num_poses))
    cosine = np.empty((num, num_poses))
    for r in range(num):
        x0, y0 = origin[r, 0], origin[r, 1]
        c, s = c0[r, 0], s0[r, 0]
        out[r, 0] = origin[r]
        for i in range(num_poses):
            out[r, i + 1, 0] = c * local[r, i, 0] + -s * local[r, i, 1] + x0
            out[r, i + 1, 1] = s * local[r, i, 0] + c * local[r, i, 1] + y0
            sine[r, i] = s * cos_l[r, i] + c * sin_l[r, i]
            cosine[r, i] = c * cos_l[r, i] + -s * sin_l[r, i]
    return out, sine, cosine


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
    origin = one_per_row(initial_pose, num_proposals, (3,))
    values = _absolute_nodes(origin, plans)
    stamps = one_per_row(timestamp_us, num_proposals, (), np.int64)
    truncation = profile.microsecond_truncation
    node_us = _plan_node_times_us(
        stamps, num_poses, float(interval_s), int(round(interval_s * 1e6)), truncation
    )
    return _resample(node_us, values, stamps, truncation)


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
    stamps = one_per_row(timestamp_us, len(poses), (), np.int64)
    node_us = stamps[:, None] + np.arange(poses.shape[1], dtype=np.int64) * int(interval_s * 1e6)
    return _resample(node_us, poses, stamps, profile.microsecond_truncation)
