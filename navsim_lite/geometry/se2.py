"""SE(2) helpers over batched ``(..., 3)`` pose arrays ``(x, y, heading)``."""

from __future__ import annotations

import numpy as np
from numba import njit, vectorize

# Two angle wraps, each as a numpy function and its compiled scalar twin (same expression, tested):
# nuPlan's ``principal_value`` (a modulo, result in [-pi, pi)), whose twins agree bit for bit, and NAVSIM's
# ``normalize_angle`` (arctan2 of sine and cosine, result in [-pi, pi]), whose twins agree to 1 ulp only
# (numpy's vectorised sin/cos round differently from the libm calls numba makes). The two wraps differ in
# the last bits too, so each caller keeps the one, and the twin, it used when parity was established.


def wrap_angle(angle: np.ndarray | float) -> np.ndarray:
    """Wrap angles to [-pi, pi) (the principal value nuPlan's ``principal_value`` returns)."""
    return (np.asarray(angle) + np.pi) % (2.0 * np.pi) - np.pi


@njit(cache=True)
def wrap_angle_scalar(angle: float) -> float:
    """`wrap_angle` of one float, for compiled loops (Python's float modulo is numpy's remainder)."""
    return (angle + np.pi) % (2.0 * np.pi) - np.pi


def normalize_angle(angle: np.ndarray | float) -> np.ndarray:
    """NAVSIM's ``normalize_angle``: ``arctan2(sin, cos)``, in [-pi, pi]."""
    return np.arctan2(np.sin(angle), np.cos(angle))


@njit(cache=True)
def normalize_angle_scalar(angle: float) -> float:
    """`normalize_angle` of one float, for compiled loops."""
    return np.arctan2(np.sin(angle), np.cos(angle))


def relative_to_absolute(origin: np.ndarray, local: np.ndarray) -> np.ndarray:
    """Compose local poses ``(..., 3)`` expressed in the frame of ``origin`` ``(3,)`` into global poses."""
    local = np.asarray(local, dtype=np.float64)
    x0, y0, h0 = (float(v) for v in origin)
    cos, sin = np.cos(h0), np.sin(h0)
    out = np.empty_like(local)
    out[..., 0] = x0 + cos * local[..., 0] - sin * local[..., 1]
    out[..., 1] = y0 + sin * local[..., 0] + cos * local[..., 1]
    out[..., 2] = wrap_angle(h0 + local[..., 2])
    return out


def absolute_to_relative(origin: np.ndarray, poses: np.ndarray) -> np.ndarray:
    """Express global poses ``(..., 3)`` in the frame of ``origin`` ``(3,)``."""
    poses = np.asarray(poses, dtype=np.float64)
    x0, y0, h0 = (float(v) for v in origin)
    cos, sin = np.cos(h0), np.sin(h0)
    dx = poses[..., 0] - x0
    dy = poses[..., 1] - y0
    out = np.empty_like(poses)
    out[..., 0] = cos * dx + sin * dy
    out[..., 1] = -sin * dx + cos * dy
    out[..., 2] = wrap_angle(poses[..., 2] - h0)
    return out


def rotate_vectors(vectors: np.ndarray, angle: np.ndarray | float) -> np.ndarray:
    """Rotate 2-D vectors ``(..., 2)`` counter-clockwise by ``angle`` (broadcast over the leading axes)."""
    vectors = np.asarray(vectors, dtype=np.float64)
    cos, sin = np.cos(angle), np.sin(angle)
    out = np.empty_like(vectors)
    out[..., 0] = cos * vectors[..., 0] - sin * vectors[..., 1]
    out[..., 1] = sin * vectors[..., 0] + cos * vectors[..., 1]
    return out


@njit(cache=True)
def fused_multiply_add(a, b, c):
    """``a * b + c`` rounded once (an FMA), emulated (floats, or arrays elementwise): Dekker's exact
    product ``a * b = p + e``, then Knuth's two-sum of ``p + c``."""
    p = a * b
    split = 134217729.0  # 2**27 + 1
    t = split * a
    a_hi = t - (t - a)
    a_lo = a - a_hi
    t = split * b
    b_hi = t - (t - b)
    b_lo = b - b_hi
    e = ((a_hi * b_hi - p) + a_hi * b_lo + a_lo * b_hi) + a_lo * b_lo
    s = p + c
    z = s - p
    t = (p - (s - z)) + (c - z)
    return s + (t + e)


@njit(cache=True, error_model="numpy")
def _heading_cosine_scalar(pose_x, pose_y, cos, sin, point_x, point_y):
    dx, dy = point_x - pose_x, point_y - pose_y
    norm = np.sqrt(fused_multiply_add(dy, dy, dx * dx))
    return fused_multiply_add(sin, dy / norm, cos * (dx / norm))


@vectorize(["float64(float64, float64, float64, float64, float64, float64)"], cache=True)
def _heading_cosine(pose_x, pose_y, cos, sin, point_x, point_y):
    """The dot product of the heading ``(cos, sin)`` with the unit vector from the pose to the point (NaN
    where they coincide); elementwise."""
    return _heading_cosine_scalar(pose_x, pose_y, cos, sin, point_x, point_y)


def relative_angle(poses: np.ndarray, points: np.ndarray) -> np.ndarray:
    """nuPlan's ``get_agent_relative_angle``: the angle between each pose's heading and the vector from the
    pose to a point, ``arccos`` of a dot product that is *not* clipped, so it is NaN when rounding pushes the
    dot product past 1 (then the point is neither ahead nor behind). ``poses (..., >=3)``, ``points (..., 2)``.

    NAVSIM computes the norm and the dot product with ``np.dot`` on 2-vectors, which OpenBLAS evaluates
    with fused multiply-adds; the same rounding is reproduced here elementwise (numpy's trig, the
    arithmetic between it compiled)."""
    poses = np.asarray(poses, dtype=np.float64)
    points = np.asarray(points, dtype=np.float64)
    headings = poses[..., 2]
    with np.errstate(divide="ignore", invalid="ignore"):
        dot = _heading_cosine(poses[..., 0], poses[..., 1], np.cos(headings), np.sin(headings), points[..., 0],
                              points[..., 1])  # fmt: skip
        return np.arccos(dot)
