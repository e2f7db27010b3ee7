"""The compiled kernels of the warm scoring path against the numpy forms they replace, bit for bit on
random inputs (the scores' parity with NAVSIM rests on the numpy forms' rounding)."""

import numpy as np
import pytest

from navsim_lite.geometry.boxes import box_corners, ego_coords, segment_overlaps_convex
from navsim_lite.geometry.se2 import fused_multiply_add, normalize_angle, relative_angle
from navsim_lite.metrics import comfort, ddc
from navsim_lite.scene.vehicle import PACIFICA
from navsim_lite.simulation import lqr, trajectory
from navsim_lite.simulation.profiles import PROFILES
from navsim_lite.simulation.state import NUM_STATES, StateIndex


def _numpy_windows(centres, mask, horizon):
    """DDC's window sums as numpy writes them: norms of the displacements, zeroed outside the mask, and
    one ``np.sum`` per window."""
    progress = np.zeros(mask.shape)
    progress[:, 1:] = np.linalg.norm(centres[:, 1:] - centres[:, :-1], axis=-1)
    progress[~mask] = 0.0
    return np.stack(
        [progress[:, max(0, t - horizon) : t + 1].sum(axis=-1) for t in range(mask.shape[1])], axis=-1
    )


@pytest.mark.parametrize("horizon", [1, 7, 10, 20, 200])
def test_ddc_windows_add_as_numpy_sums(horizon):
    rng = np.random.default_rng(horizon)
    num_rows, num_steps = 64, 301
    # UTM-like positions with steps of a few centimetres to metres, so that rounding matters
    steps = rng.normal(size=(num_rows, num_steps, 2)) * 10 ** rng.uniform(-2, 0.5, (num_rows, 1, 1))
    centres = np.array([664_210.123, 3_997_345.678]) + np.cumsum(steps, axis=1)
    mask = rng.random((num_rows, num_steps)) < rng.random((num_rows, 1))
    mask[:4] = False
    # the kernel reads the strided views the scorer passes (centres of the coords, flags of the areas)
    coords = np.repeat(centres[:, :, None], 5, axis=2)
    areas = np.repeat(mask[..., None], 3, axis=-1)
    windows = ddc.oncoming_progress_windows(coords[:, :, 4], areas, 1.0 / horizon)
    assert int(1.0 / (1.0 / horizon)) == horizon
    expected = _numpy_windows(centres, mask, horizon)
    assert windows.tobytes() == expected.tobytes()
    assert not windows[:4].any() and windows[4:].any()


def test_pairwise_sum_is_numpys_on_every_length():
    rng = np.random.default_rng(0)
    for num in [*range(1, 140), 255, 256, 257, 1031]:
        values = rng.random(num) * 10 ** rng.uniform(-3, 3, num)
        assert ddc._numpy_sum(values) == values.sum(), num


def _numpy_profiles(poses, profile):
    """The reference profile fit as numpy writes it (velocity: the least-squares solution integrated with
    ``np.cumsum``; curvature: the tridiagonal fit's right-hand side and differences with numpy)."""
    dt = lqr.DISCRETIZATION_TIME_S
    differences = np.diff(poses, axis=1)
    headings = poses[:, :-1, 2]
    projected = np.cos(headings) * differences[..., 0] + np.sin(headings) * differences[..., 1]
    operator = lqr._velocity_fit_operator(
        differences.shape[1], profile.buggy_jerk_matrix, profile.pseudo_inverse
    )
    solution = (projected[:, None, :] @ operator.T)[:, 0, :]

    def integrate(initial, derivatives):
        out = np.empty((len(initial), derivatives.shape[-1] + 1))
        out[:, 0] = initial + 0.0
        np.cumsum(derivatives * dt, axis=-1, out=out[:, 1:])
        out[:, 1:] += initial[:, None]
        return out

    velocity = integrate(solution[:, 0], solution[:, 1:])
    coupling = lqr.CURVATURE_RATE_PENALTY / dt**4
    diagonal = velocity**2 + 2.0 * coupling
    diagonal[:, 0] = velocity[:, 0] ** 2 + lqr.INITIAL_CURVATURE_PENALTY / dt**2 + coupling
    diagonal[:, -1] = velocity[:, -1] ** 2 + coupling
    rhs = velocity * normalize_angle(differences[..., 2])
    u = lqr._solve_tridiagonal(diagonal, rhs, coupling)
    return velocity, integrate(u[:, 0] / dt, np.diff(u, axis=1) / dt**2)


@pytest.mark.parametrize("name", list(PROFILES))
def test_reference_profile_fit_equals_the_numpy_form(name):
    rng = np.random.default_rng(7)
    num = 200
    speed = rng.uniform(0.0, 25.0, (num, 1))
    heading = rng.uniform(-np.pi, np.pi, (num, 1)) + np.cumsum(rng.normal(0, 0.05, (num, 41)), axis=1)
    steps = speed[..., None] * 0.1 * np.stack([np.cos(heading), np.sin(heading)], axis=-1)
    poses = np.concatenate(
        [np.array([664_210.123, 3_997_345.678]) + np.cumsum(steps, axis=1), heading[..., None]], axis=-1
    )
    poses[::5] = poses[::5, :1]  # standing still
    velocity, curvature = lqr.fit_reference_profiles(poses, PROFILES[name])
    expected_velocity, expected_curvature = _numpy_profiles(poses, PROFILES[name])
    assert velocity.tobytes() == expected_velocity.tobytes()
    assert curvature.tobytes() == expected_curvature.tobytes()


@pytest.mark.parametrize("truncation", [True, False])
@pytest.mark.parametrize("interval_s", [0.5, 0.1, 0.25, 0.3])
def test_node_and_sample_times_equal_the_numpy_form(truncation, interval_s):
    """NAVSIM's float-seconds times (``np.arange`` in seconds, ``astype(int64)``), at realistic timestamps."""
    rng = np.random.default_rng(3)
    stamps = rng.integers(1_500_000_000_000_000, 1_700_000_000_000_000, 500)
    num_poses = 8
    node = trajectory._plan_node_times_us(
        stamps, num_poses, interval_s, int(round(interval_s * 1e6)), truncation
    )
    samples = np.array([[trajectory._sample_time_us(t, k, truncation) for k in range(41)] for t in stamps])
    if truncation:
        start_s = (stamps * 1e-6)[:, None]
        delta = (start_s + interval_s) - start_s
        expected = (((start_s + np.arange(num_poses) * delta) + interval_s) * 1e6).astype(np.int64)
        expected_samples = ((np.arange(0.0, 4.1, 0.1) + start_s) * 1e6).astype(np.int64)
    else:
        expected = stamps[:, None] + np.arange(1, num_poses + 1) * int(round(interval_s * 1e6))
        expected_samples = stamps[:, None] + np.arange(41) * 100_000
    assert np.array_equal(node, np.concatenate([stamps[:, None], expected], axis=1))
    assert np.array_equal(samples, expected_samples)
    if truncation:  # the float path does move some times off the exact microsecond
        assert not np.array_equal(samples, stamps[:, None] + np.arange(41) * 100_000)


def test_absolute_nodes_equal_the_numpy_composition():
    rng = np.random.default_rng(4)
    num = 300
    origin = np.column_stack(
        [rng.uniform(-1e6, 1e6, num), rng.uniform(-4e6, 4e6, num), rng.uniform(-np.pi, np.pi, num)]
    )
    local = np.stack([rng.uniform(-50, 80, (num, 8)), rng.uniform(-20, 20, (num, 8)),
                      rng.uniform(-4, 4, (num, 8))], axis=-1)  # fmt: skip
    x0, y0, h0 = (origin[:, i, None] for i in range(3))
    c0, s0 = np.cos(h0), np.sin(h0)
    cos_l, sin_l = np.cos(local[..., 2]), np.sin(local[..., 2])
    expected = np.empty_like(local)
    expected[..., 0] = c0 * local[..., 0] + -s0 * local[..., 1] + x0
    expected[..., 1] = s0 * local[..., 0] + c0 * local[..., 1] + y0
    expected[..., 2] = np.arctan2(s0 * cos_l + c0 * sin_l, c0 * cos_l + -s0 * sin_l)
    nodes = trajectory._absolute_nodes(origin, local)
    assert nodes.tobytes() == np.concatenate([origin[:, None], expected], axis=1).tobytes()
    # one origin for every row (the broadcast view the scorer passes)
    shared = trajectory._absolute_nodes(np.broadcast_to(origin[0], (num, 3)), local)
    assert shared.tobytes() == trajectory._absolute_nodes(np.tile(origin[0], (num, 1)), local).tobytes()


def _numpy_comfort_signals(states, interval_s, lon_lat_window, jerk_window, lon, lat):
    """The six rounded comfort signals as numpy writes them (`comfort`'s readable helpers)."""
    ax, ay = states[..., StateIndex.ACCELERATION_X], states[..., StateIndex.ACCELERATION_Y]
    headings = comfort.phase_unwrap(states[..., StateIndex.HEADING])

    def rounded(values):
        return np.round(values, comfort.DECIMALS)

    smoothed = comfort.smoothed_acceleration(np.stack([np.hypot(ax, ay), lon]))
    return np.stack(
        [
            *comfort.smoothed_acceleration(np.stack([lon, lat]), lon_lat_window),
            *rounded(comfort.derivative(smoothed, interval_s, jerk_window)),
            rounded(comfort.derivative(headings, interval_s, poly_order=3, order=2)),
            rounded(comfort.derivative(headings, interval_s)),
        ]
    )


@pytest.mark.parametrize("num", [1, 2, 3, 300])
@pytest.mark.parametrize("windows", [(None, None), (8, 15)])
def test_comfort_signals_equal_the_numpy_form(windows, num):
    """Also for one, two and three rows: the stacked products' vectors then sit at other offsets."""
    rng = np.random.default_rng(5 + num)
    num_steps = 41
    states = rng.normal(size=(num, num_steps, NUM_STATES)) * rng.uniform(0.01, 5.0, (num, 1, 1))
    # headings that cross +-pi (the unwrap) and large ones
    states[..., StateIndex.HEADING] = np.cumsum(rng.normal(0.0, 0.8, (num, num_steps)), axis=1) + 3.0
    states[::7, :, StateIndex.HEADING] += 40.0
    lon_lat_window, jerk_window = windows
    if lon_lat_window is None:
        lon, lat = states[..., StateIndex.ACCELERATION_X], states[..., StateIndex.ACCELERATION_Y]
        keywords = {}
    else:
        lon, lat = rng.normal(size=(2, num, num_steps))
        keywords = dict(lon_lat_window=8, jerk_window=15, lon_acceleration=lon, lat_acceleration=lat)
    signals = comfort.comfort_signals(states, 0.1, **keywords)
    expected = _numpy_comfort_signals(
        states, 0.1, lon_lat_window or num_steps, jerk_window or num_steps, lon, lat
    )
    assert signals.tobytes() == expected.tobytes()
    checks = comfort.comfort_checks(states, 0.1, **keywords)
    within = (signals > comfort._LOW[:, None, None]) & (signals < comfort._HIGH[:, None, None])
    assert np.array_equal(checks, within.all(axis=-1).T)
    assert num < 300 or (checks.any() and not checks.all())


def _numpy_fma(a, b, c):
    """The emulated FMA as numpy wrote it: Dekker's product, then the two-sum."""
    p = a * b
    t = 134217729.0 * a
    a_hi = t - (t - a)
    a_lo = a - a_hi
    t = 134217729.0 * b
    b_hi = t - (t - b)
    b_lo = b - b_hi
    e = ((a_hi * b_hi - p) + a_hi * b_lo + a_lo * b_hi) + a_lo * b_lo
    s = p + c
    z = s - p
    return s + (((p - (s - z)) + (c - z)) + e)


def test_relative_angle_rounds_as_the_numpy_form():
    rng = np.random.default_rng(11)
    num = 200_000
    headings = rng.uniform(-7, 7, num)
    poses = np.stack([rng.uniform(-1e6, 1e6, num), rng.uniform(-1e6, 1e6, num), headings], axis=1)
    points = poses[:, :2] + rng.normal(size=(num, 2)) * 10 ** rng.uniform(-8, 3, (num, 1))
    points[:500] = poses[:500, :2]  # coincident: NaN
    ahead = rng.uniform(1, 50, (2000, 1)) * np.stack(
        [np.cos(headings[500:2500]), np.sin(headings[500:2500])], 1
    )
    points[500:2500] = poses[500:2500, :2] + ahead  # exactly ahead: the dot product rounds past 1 at times
    dx, dy = points[:, 0] - poses[:, 0], points[:, 1] - poses[:, 1]
    with np.errstate(divide="ignore", invalid="ignore"):
        norm = np.sqrt(_numpy_fma(dy, dy, dx * dx))
        expected = np.arccos(_numpy_fma(np.sin(headings), dy / norm, np.cos(headings) * (dx / norm)))
    angles = relative_angle(poses, points)
    assert angles.tobytes() == expected.tobytes()
    assert np.isnan(angles[:500]).all() and np.isnan(angles[500:2500]).any()
    a, b, c = rng.normal(size=(3, num)) * 10 ** rng.uniform(-5, 5, (3, num))
    assert fused_multiply_add(a, b, c).tobytes() == _numpy_fma(a, b, c).tobytes()


def _numpy_segment_overlaps_convex(p0, p1, polygon):
    """Separating axes as numpy wrote them: segment normal and direction, polygon edge normals, projections
    with ``einsum``."""
    direction = p1 - p0
    normal = np.stack([-direction[..., 1], direction[..., 0]], axis=-1)[..., None, :]
    edges = np.roll(polygon, -1, axis=-2) - polygon
    axes = np.concatenate(
        [normal, direction[..., None, :], np.stack([-edges[..., 1], edges[..., 0]], axis=-1)], axis=-2
    )
    segment = np.einsum("...vk,...ak->...av", np.stack([p0, p1], axis=-2), axes)
    shape = np.einsum("...vk,...ak->...av", polygon, axes)
    return ~((segment.max(-1) < shape.min(-1)) | (shape.max(-1) < segment.min(-1))).any(axis=-1)


def test_segment_overlaps_convex_as_the_numpy_form():
    rng = np.random.default_rng(12)
    num = 100_000
    boxes = box_corners(rng.uniform(-5, 5, (num, 2)), rng.uniform(-4, 4, num), rng.uniform(0.5, 3, num), 1.0)
    p0 = rng.uniform(-8, 8, (num, 2))
    p1 = p0 + rng.normal(size=(num, 2)) * 2
    # exact ties: axis-aligned integer squares and integer segments touching their sides or corners
    centres = rng.integers(-4, 4, (num, 2)).astype(float)
    squares = centres[:, None] + np.array([[1.0, 1.0], [-1.0, 1.0], [-1.0, -1.0], [1.0, -1.0]])
    q0 = centres + np.stack([rng.choice([-1.0, 1.0], num), rng.integers(-3, 3, num)], axis=1)
    q1 = q0 + rng.integers(-2, 3, (num, 2))
    for a, b, polygon in ((p0, p1, boxes), (q0, q1, squares)):
        touching = segment_overlaps_convex(a, b, polygon)
        assert np.array_equal(touching, _numpy_segment_overlaps_convex(a, b, polygon))
        assert 0.05 < touching.mean() < 0.95
    assert segment_overlaps_convex(p0[0], p1[0], boxes[0]).shape == ()


def test_ego_coords_round_as_the_numpy_form():
    rng = np.random.default_rng(13)
    poses = np.concatenate([rng.normal(size=(50, 41, 3)) * 50, rng.uniform(-1e6, 1e6, (50, 41, 3))])
    vehicle = PACIFICA
    headings = poses[..., 2]
    cos, sin = np.cos(headings), np.sin(headings)
    centre = np.stack(
        [
            poses[..., 0] + vehicle.rear_axle_to_center * cos,
            poses[..., 1] + vehicle.rear_axle_to_center * sin,
        ],
        axis=-1,
    )
    expected = np.concatenate(
        [box_corners(centre, headings, vehicle.half_length, vehicle.half_width), centre[..., None, :]],
        axis=-2,
    )
    states = np.zeros((100, 41, NUM_STATES))
    states[..., :3] = poses
    assert ego_coords(states, vehicle).tobytes() == expected.tobytes()  # strided poses, as the scorer passes
    assert ego_coords(poses[3, 7], vehicle).tobytes() == expected[3, 7].tobytes()
