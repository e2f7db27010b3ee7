"""Batched LQR tracker of NAVSIM's PDM simulator (pdm-score.md §1.4), for P proposals at once.

The reference velocity and curvature profiles are regularised least-squares fits over the 41 reference
poses; each step then solves a one-step longitudinal LQR and a 10-step linear time-varying lateral LQR.
The per-step tracker is a compiled scalar kernel (`tracker_command`): the lateral rollout is written as
running sums over the horizon, each adding in the same order as NAVSIM's per-step matrix products, so the
arithmetic is the same. The velocity fit's operator is the same for every proposal and is computed once;
the curvature fit is a tridiagonal solve (see `_fit_curvature`). Parity with the official code on the 36
cases: simulated states within 1.1e-12 m.
"""

from __future__ import annotations

from functools import lru_cache

import numpy as np
from numba import njit

from navsim_lite.geometry.se2 import normalize_angle, normalize_angle_scalar
from navsim_lite.simulation.profiles import SimulationProfile

DISCRETIZATION_TIME_S = 0.1
TRACKING_HORIZON = 10
Q_LONGITUDINAL = 10.0
R_LONGITUDINAL = 1.0
Q_LATERAL = (1.0, 10.0, 0.0)  # lateral error, heading error, steering angle
R_LATERAL = 1.0
JERK_PENALTY = 1e-4
CURVATURE_RATE_PENALTY = 1e-2
INITIAL_CURVATURE_PENALTY = 1e-10
STOPPING_GAIN = 0.5
STOPPING_VELOCITY = 0.2  # m/s


def _difference_matrix(rows: int, buggy: bool) -> np.ndarray:
    """``(rows, rows + 1)`` first-difference matrix. NAVSIM's version assigns +I to the super-diagonal and
    then -I to the leading square block, which erases all but the last +1 (navsim#52, #136)."""
    matrix = np.zeros((rows, rows + 1), dtype=np.float64)
    eye = np.eye(rows, dtype=np.float64)
    if buggy:
        matrix[:, 1:] = eye
        matrix[:, :-1] = -eye
    else:
        matrix[:, :-1] -= eye
        matrix[:, 1:] += eye
    return matrix


def _inverse(matrix: np.ndarray, pseudo_inverse: bool) -> np.ndarray:
    return np.linalg.pinv(matrix) if pseudo_inverse else np.linalg.inv(matrix)


@lru_cache(maxsize=8)
def _velocity_fit_operator(num_displacements: int, buggy: bool, pseudo_inverse: bool) -> np.ndarray:
    """The velocity fit's least-squares operator ``(M, M)`` = inv(CᵀC + λRᵀR) Cᵀ, where row i of C holds the
    time coefficients of displacement i (dt for v0, dt² for every earlier acceleration). NAVSIM's design
    matrix is C scaled row-wise by (cos hᵢ, sin hᵢ); since cos² + sin² = 1 its normal matrix is CᵀC for every
    proposal, so the (pseudo-)inverse is computed once and applied to the heading-projected displacements."""
    dt = DISCRETIZATION_TIME_S
    coefficients = np.tril(np.full((num_displacements, num_displacements), dt**2))
    coefficients[:, 0] = dt
    band = _difference_matrix(num_displacements - 2, buggy)
    regulariser = np.hstack([np.zeros((len(band), 1)), band])
    normal = coefficients.T @ coefficients + JERK_PENALTY * regulariser.T @ regulariser
    return _inverse(normal, pseudo_inverse) @ coefficients.T


def fit_reference_profiles(poses: np.ndarray, profile: SimulationProfile) -> tuple[np.ndarray, np.ndarray]:
    """Velocity and curvature profiles ``(P, 40)`` fitted to reference poses ``(P, 41, 3)``.

    The trigonometry and the fit's matrix product stay numpy calls (their rounding is what parity was
    established with); the arithmetic between them runs compiled, in the same IEEE operations."""
    headings = poses[:, :-1, 2]
    # Displacement i projected on its start heading; the least-squares right-hand side Aᵀy = Cᵀ(this).
    projected, heading_steps = _project_displacements(poses, np.cos(headings), np.sin(headings))
    operator = _velocity_fit_operator(projected.shape[1], profile.buggy_jerk_matrix, profile.pseudo_inverse)
    # One small product per row (a stacked matmul), never one big product whose blocking depends on the
    # batch size: a plan then scores bit-identically alone or among 8192 others.
    solution = (projected[:, None, :] @ operator.T)[:, 0, :]
    return _velocity_and_curvature(solution, normalize_angle(heading_steps))


@njit(cache=True)
def _project_displacements(poses: np.ndarray, cos_h: np.ndarray, sin_h: np.ndarray):
    """``(P, M)`` each displacement ``cos h * dx + sin h * dy`` on its start heading, and ``(P, M)`` the
    heading differences (``np.diff`` of the heading column)."""
    num, num_displacements = cos_h.shape
    projected = np.empty((num, num_displacements))
    heading_steps = np.empty((num, num_displacements))
    for r in range(num):
        for i in range(num_displacements):
            dx = poses[r, i + 1, 0] - poses[r, i, 0]
            dy = poses[r, i + 1, 1] - poses[r, i, 1]
            projected[r, i] = cos_h[r, i] * dx + sin_h[r, i] * dy
            heading_steps[r, i] = poses[r, i + 1, 2] - poses[r, i, 2]
    return projected, heading_steps


@njit(cache=True)
def _velocity_and_curvature(solution: np.ndarray, heading_displacements: np.ndarray):
    """The velocity profile (the fit's initial velocity and accelerations integrated) and the curvature
    profile fitted to it (`_fit_curvature`), ``(P, M)`` each."""
    dt = DISCRETIZATION_TIME_S
    velocity = _integrate(solution[:, 0], solution[:, 1:], dt)
    initial_curvature, curvature_rates = _fit_curvature(heading_displacements, velocity)
    return velocity, _integrate(initial_curvature, curvature_rates, dt)


@njit(cache=True)
def _fit_curvature(heading_displacements: np.ndarray, velocity: np.ndarray):
    """Initial curvature and curvature rates ``(P,), (P, M-1)``: the regularised least squares
    min |y - A x|^2 + x^T Q x with A[i, 0] = v_i dt, A[i, j] = v_i dt^2 (1 <= j <= i), Q = diag(1e-10, 1e-2...).

    Substituting u_i = dt x_0 + dt^2 (x_1 + ... + x_i) (so that (A x)_i = v_i u_i) turns the normal
    equations into a symmetric positive definite *tridiagonal* system, solved for all proposals at once by
    the Thomas algorithm. NAVSIM forms the dense 40x40 normal matrix and applies ``np.linalg.pinv``; its
    eigenvalues are >= 1e-10, so pinv's 1e-15 relative cutoff would only drop one if the largest exceeded
    1e5, which needs speeds above ~450 m/s: the two agree to rounding (parity cases: < 1e-11 m)."""
    coupling = _CURVATURE_COUPLING
    diagonal = velocity * velocity + 2.0 * coupling
    diagonal[:, 0] = velocity[:, 0] * velocity[:, 0] + _INITIAL_CURVATURE_WEIGHT + coupling
    diagonal[:, -1] = velocity[:, -1] * velocity[:, -1] + coupling
    u = _solve_tridiagonal(diagonal, velocity * heading_displacements, coupling)
    return u[:, 0] / DISCRETIZATION_TIME_S, (u[:, 1:] - u[:, :-1]) / _DT_SQUARED


# The fit's constants as Python computes them (a compiled ``dt**4`` may round differently).
_DT_SQUARED = DISCRETIZATION_TIME_S**2
_CURVATURE_COUPLING = CURVATURE_RATE_PENALTY / DISCRETIZATION_TIME_S**4
_INITIAL_CURVATURE_WEIGHT = INITIAL_CURVATURE_PENALTY / DISCRETIZATION_TIME_S**2


@njit(cache=True)
def _solve_tridiagonal(diagonal: np.ndarray, rhs: np.ndarray, coupling: float) -> np.ndarray:
    """Thomas algorithm, row by row, for the systems ``(P, M)`` with off-diagonals all -coupling."""
    num_rows, num = rhs.shape
    factor = np.empty(num)
    modified = np.empty(num)
    u = np.empty_like(rhs)
    for r in range(num_rows):
        factor[0] = diagonal[r, 0]
        modified[0] = rhs[r, 0]
        for i in range(1, num):
            ratio = -coupling / factor[i - 1]
            factor[i] = diagonal[r, i] + ratio * coupling
            modified[i] = rhs[r, i] - ratio * modified[i - 1]
        u[r, num - 1] = modified[num - 1] / factor[num - 1]
        for i in range(num - 2, -1, -1):
            u[r, i] = (modified[i] + coupling * u[r, i + 1]) / factor[i]
    return u


@njit(cache=True)
def _integrate(initial: np.ndarray, derivatives: np.ndarray, dt: float) -> np.ndarray:
    """``initial + [0, cumsum(derivatives * dt)]`` per row, as numpy adds it: the running sum of the
    scaled derivatives (``np.cumsum`` adds in order), then the initial value; the leading entry is
    ``initial + 0.0`` (-0.0 + 0.0 is 0.0)."""
    num, num_derivatives = derivatives.shape
    out = np.empty((num, num_derivatives + 1))
    for r in range(num):
        out[r, 0] = initial[r] + 0.0
        running = 0.0
        for i in range(num_derivatives):
            scaled = derivatives[r, i] * dt
            running = scaled if i == 0 else running + scaled
            out[r, i + 1] = running + initial[r]
    return out


# NAVSIM's ``inverse * gain_b * Q * (v - v_ref)`` with inverse = -1 / (gain_b * Q * gain_b + R), in that order
_GAIN_B = TRACKING_HORIZON * DISCRETIZATION_TIME_S
LONGITUDINAL_GAIN = -1 / (_GAIN_B * Q_LONGITUDINAL * _GAIN_B + R_LONGITUDINAL) * _GAIN_B * Q_LONGITUDINAL


@njit(cache=True)
def tracker_command(x, y, heading, velocity, steering, step, reference, velocity_profile, curvature_profile,
                    wheel_base, speeds):  # fmt: skip
    """Acceleration and steering-rate commands of one proposal at simulation step ``step`` from its state,
    its reference poses ``(T, 3)`` and fitted profiles ``(T - 1,)``; ``speeds`` ``(H,)`` is work space.

    The lateral problem's 10-step rollout is written as running sums over the horizon; each sum adds in
    the order of NAVSIM's per-step matrix products (A <- M A, B <- M B + b, g <- M g + c), where each new
    term multiplies the previous step's value (0 before the first step)."""
    dt = DISCRETIZATION_TIME_S
    horizon = TRACKING_HORIZON
    last = velocity_profile.shape[0] - 1
    reference_index = min(step + horizon, last)
    reference_velocity = velocity_profile[reference_index]
    target_heading = reference[step, 2]
    lateral_error = (x - reference[step, 0]) * -np.sin(target_heading) + (y - reference[step, 1]) * np.cos(
        target_heading
    )
    heading_error = normalize_angle_scalar(heading - target_heading)
    velocity_error = velocity - reference_velocity
    accel = velocity_error * LONGITUDINAL_GAIN

    # Speeds over the horizon: velocity + running sum of accel * dt.
    increment = accel * dt
    speeds[0] = velocity
    running = 0.0
    for j in range(1, horizon):
        running = increment if j == 1 else running + increment
        speeds[j] = running + velocity
    # Histories of a01, a12, g1 (first), a02, b1, g0 (second) and b0 (third); the steering-angle input column
    # of B grows by dt per horizon step, independent of the state (its value before step j: input_growth).
    a01 = a12 = g1 = 0.0
    a02 = b1 = g0 = b0 = 0.0
    input_growth = 0.0
    for j in range(horizon):
        p = speeds[j] * dt  # lateral error <- heading error
        q = p / wheel_base  # heading error <- steering
        affine = speeds[j] * -curvature_profile[min(step + j, reference_index)] * dt
        if j > 0:
            a02 = a02 + p * a12
            g0 = g0 + p * g1
            b0 = b0 + p * b1
        b1 = q * input_growth if j == 0 else b1 + q * input_growth
        a01 = p if j == 0 else a01 + p
        a12 = q if j == 0 else a12 + q
        g1 = affine if j == 0 else g1 + affine
        input_growth += dt

    error0 = ((lateral_error + a01 * heading_error) + a02 * steering) + g0
    error1 = normalize_angle_scalar((heading_error + a12 * steering) + g1)
    weighted_b0 = b0 * Q_LATERAL[0]
    weighted_b1 = b1 * Q_LATERAL[1]
    denominator = -1.0 / ((weighted_b0 * b0 + weighted_b1 * b1) + R_LATERAL)
    steering_rate = denominator * (weighted_b0 * error0 + weighted_b1 * error1)
    if velocity <= STOPPING_VELOCITY and reference_velocity <= STOPPING_VELOCITY:
        accel = -STOPPING_GAIN * velocity_error
        steering_rate = 0.0
    return accel, steering_rate
