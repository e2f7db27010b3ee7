"""Refining a PDM-Closed proposal with a casadi MPC (planner "pdm_closed_mpc").

Kinematic bicycle on the rear axle, state (x, y, heading, v, steering), inputs (acceleration,
steering rate), dt = 0.1 s over 4 s. The path of the chosen proposal is followed by a linearised
contouring cost (lateral and heading error at the reference point each step projects to), the speed
is pulled towards the speed limit, and

- the comfort bounds of pdm-score.md §3.7 are hard constraints, with margins, because the scorer
  measures comfort after its own LQR tracker re-simulates the plan;
- clearance to the objects that enter the path's corridor is a soft constraint on the arc position
  of the ego front: gap + headway·v behind their rear, where each lead is assumed to decelerate from
  its current speed (the forecast's constant velocity is what makes PDM-Closed run into braking leads);
- clearance to the drivable-area boundary is a soft constraint on the lateral offset of the ego's
  sides and front corners, against the free lateral interval measured along the path.

The problem is built once per process (``expand=True``; ipopt by default, sqpmethod + qrqp on
request) as one casadi Function, and solved twice per scene, warm-started: around the proposal, then
around the first solution re-projected onto the path. A failed solve drives the proposal.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from navsim_lite.errors import InputError
from navsim_lite.geometry.boxes import corners_of_boxes
from navsim_lite.geometry.polylines import Path
from navsim_lite.planning.idm import Corridor
from navsim_lite.scene.vehicle import PACIFICA, VehicleParameters

HORIZON = 40
DT = 0.1
# Comfort bounds of pdm-score.md §3.7, with the margins our constraints keep from them.
ACCEL_BOUNDS = (-4.05 + 0.8, 2.40 - 0.4)
JERK_BOUND = 4.13 - 1.3
YAW_RATE_BOUND = 0.95 - 0.15
YAW_ACCEL_BOUND = 1.93 - 0.5
MAX_STEER = 0.6
GAP = 2.0  # m between the ego front and a lead's rear
HEADWAY = 1.0  # s, on top of GAP: keeps NAVSIM's 0.9 s constant-velocity TTC projection clear
# The plan is driven open loop for 4 s while the forecast assumes constant velocity, but leads slow down
# (junctions, queues) and PDM-Closed's IDM collides when they do. The MPC follows a pessimistic lead that
# decelerates at this rate from the current frame until it stops.
LEAD_DECEL = 1.0  # m/s^2
SIDE_MARGIN = 0.2  # m between the ego's side and the drivable-area boundary
LATERAL_SEARCH = 6.0  # m each side when measuring the free lateral interval


@dataclass(frozen=True)
class MPCWeights:
    lateral: float = 2.0
    heading: float = 4.0
    speed: float = 0.3
    accel: float = 0.2
    jerk: float = 0.5
    steer_rate: float = 8.0
    slack: float = 1e3


@dataclass(frozen=True, eq=False)
class MPCResult:
    """``poses`` ``(HORIZON + 1, 3)`` and ``speed`` ``(HORIZON + 1,)`` of the refined plan, ``success``."""

    poses: np.ndarray
    speed: np.ndarray
    success: bool


class _Problem:
    """The parametrised casadi problem, built once per process."""

    def __init__(self, vehicle: VehicleParameters, weights: MPCWeights, solver: str = "ipopt"):
        try:
            import casadi as ca
        except ModuleNotFoundError:  # 277 MB with Ipopt, so an extra: only this planner needs it
            raise InputError("pdm_closed_mpc needs casadi (pip install 'navsim-lite[mpc]')") from None

        n = HORIZON
        opti = ca.Opti()
        x = opti.variable(5, n + 1)  # x, y, heading, v, steering
        u = opti.variable(2, n)  # accel, steering rate
        lead_slack = opti.variable(1, n + 1)
        side_slack = opti.variable(1, n + 1)
        self.x0 = opti.parameter(5)
        self.a0 = opti.parameter()
        self.ref = opti.parameter(3, n + 1)  # reference point x, y, heading per step
        self.v_ref = opti.parameter(1, n + 1)
        self.lead_along = opti.parameter(1, n + 1)  # max (along + headway v) per step
        self.lat_lo = opti.parameter(1, n + 1)  # free lateral interval for the rear-axle point
        self.lat_hi = opti.parameter(1, n + 1)
        self.front_lo = opti.parameter(1, n + 1)  # the same, front_length further along the path
        self.front_hi = opti.parameter(1, n + 1)
        wb = vehicle.wheel_base
        opti.subject_to(x[:, 0] == self.x0)
        for k in range(n):
            xk = x[:, k]
            step = ca.vertcat(
                xk[3] * ca.cos(xk[2]),
                xk[3] * ca.sin(xk[2]),
                xk[3] * ca.tan(xk[4]) / wb,
                u[0, k],
                u[1, k],
            )
            opti.subject_to(x[:, k + 1] == xk + DT * step)
        cost = 0
        tangent_x, tangent_y = ca.cos(self.ref[2, :]), ca.sin(self.ref[2, :])
        dx = x[0, :] - self.ref[0, :]
        dy = x[1, :] - self.ref[1, :]
        along = dx * tangent_x + dy * tangent_y
        lateral = -dx * tangent_y + dy * tangent_x
        cost += weights.lateral * ca.sumsqr(lateral) + weights.heading * ca.sumsqr(x[2, :] - self.ref[2, :])
        cost += weights.speed * ca.sumsqr(x[3, :] - self.v_ref)
        accel = u[0, :]
        jerk = ca.horzcat(accel[0] - self.a0, ca.diff(accel)) / DT
        cost += weights.accel * ca.sumsqr(accel) + weights.jerk * ca.sumsqr(jerk)
        cost += weights.steer_rate * ca.sumsqr(u[1, :])
        cost += weights.slack * (ca.sum2(lead_slack) + ca.sum2(side_slack)) + weights.slack * (
            ca.sumsqr(lead_slack) + ca.sumsqr(side_slack)
        )
        opti.minimize(cost)
        yaw_rate = x[3, :] * ca.tan(x[4, :]) / wb
        opti.subject_to(opti.bounded(ACCEL_BOUNDS[0], accel, ACCEL_BOUNDS[1]))
        opti.subject_to(opti.bounded(-JERK_BOUND, jerk[1:], JERK_BOUND))
        opti.subject_to(opti.bounded(-YAW_RATE_BOUND, yaw_rate[1:], YAW_RATE_BOUND))
        opti.subject_to(opti.bounded(-YAW_ACCEL_BOUND, ca.diff(yaw_rate[1:]) / DT, YAW_ACCEL_BOUND))
        opti.subject_to(opti.bounded(-MAX_STEER, x[4, 1:], MAX_STEER))
        opti.subject_to(x[3, 1:] >= 0)
        opti.subject_to(lead_slack >= 0)
        opti.subject_to(side_slack >= 0)
        opti.subject_to(along + HEADWAY * x[3, :] <= self.lead_along + lead_slack)
        half_width = vehicle.half_width + SIDE_MARGIN
        opti.subject_to(lateral + half_width <= self.lat_hi + side_slack)
        opti.subject_to(lateral - half_width >= self.lat_lo - side_slack)
        # The front corners: the rear-axle offset plus the heading error swung over the front length
        # (small-angle), against the free interval where the front is.
        front_lateral = lateral + vehicle.front_length * (x[2, :] - self.ref[2, :])
        opti.subject_to(front_lateral + half_width <= self.front_hi + side_slack)
        opti.subject_to(front_lateral - half_width >= self.front_lo - side_slack)
        opti.solver(*SOLVERS[solver])
        # One casadi Function from parameters and initial guess to the solution: no Opti bookkeeping per call.
        self.parameter_names = (
            "x0",
            "a0",
            "ref",
            "v_ref",
            "lead_along",
            "lat_lo",
            "lat_hi",
            "front_lo",
            "front_hi",
        )
        params = [getattr(self, name) for name in self.parameter_names]
        self.function = opti.to_function(
            "pdm_mpc",
            [*params, x, u, lead_slack, side_slack],
            [x, u],
            [*self.parameter_names, "x_guess", "u_guess", "lead_slack", "side_slack"],
            ["x", "u"],
        )

    def solve(self, values: dict, guess_x: np.ndarray, guess_u: np.ndarray) -> tuple[np.ndarray, bool]:
        """Warm-started solve; returns the state trajectory ``(5, HORIZON + 1)`` and success."""
        args = [values[name] for name in self.parameter_names]
        zeros = np.zeros((1, HORIZON + 1))
        try:
            x, _ = self.function(*args, guess_x, guess_u, zeros, zeros)
        except RuntimeError:
            return guess_x, False
        stats = self.function.stats()
        success = bool(stats.get("success", False)) or stats.get("return_status") in _CONVERGED
        x = np.asarray(x).reshape(5, HORIZON + 1)
        return x, success and bool(np.isfinite(x).all())


_QUIET = {"print_time": False, "error_on_fail": False}
SOLVERS = {
    "ipopt": (
        "ipopt",
        {"expand": True, **_QUIET},
        {"print_level": 0, "sb": "yes", "max_iter": 100, "tol": 1e-6, "warm_start_init_point": "yes"},
    ),
    "sqpmethod": (
        "sqpmethod",
        {
            "expand": True,
            "qpsol": "qrqp",
            "max_iter": 30,
            "print_header": False,
            "print_iteration": False,
            "print_status": False,
            "qpsol_options": {
                "print_iter": False,
                "print_header": False,
                "print_info": False,
                "error_on_fail": False,
            },
            **_QUIET,
        },
    ),
}
# sqpmethod stops with this status when the warm start is already optimal.
_CONVERGED = {"Solve_Succeeded", "Solved_To_Acceptable_Level", "Search_Direction_Becomes_Too_Small", "SOLVED"}

_PROBLEMS: dict[tuple, _Problem] = {}


def _problem(vehicle: VehicleParameters, weights: MPCWeights, solver: str = "ipopt") -> _Problem:
    key = (vehicle, weights, solver)
    if key not in _PROBLEMS:
        _PROBLEMS[key] = _Problem(vehicle, weights, solver)
    return _PROBLEMS[key]


def lead_limits(
    path: Path,
    start_progress: float,
    object_boxes: np.ndarray,
    reference_progress: np.ndarray,
    object_speed: np.ndarray,
    static: np.ndarray,
    vehicle: VehicleParameters = PACIFICA,
    corridor_length: float = 80.0,
) -> np.ndarray:
    """Per step ``k``, the largest "along" offset (rear axle, relative to the reference point at
    ``reference_progress[k]``) plus HEADWAY·v that the ego may reach: objects whose box at step ``k``
    ``object_boxes (K, N, 5+)`` overlaps the path corridor ahead of the ego bound it, each moved back to
    where it would be had it decelerated at LEAD_DECEL from its speed along the path (``object_speed
    (N,)``, 0 where ``static``), minus the ego's front length and GAP. ``(K,)``; a far value where
    nothing is ahead."""
    limit = np.full(len(reference_progress), 1e3)
    if object_boxes.shape[1] == 0:
        return limit
    corridor = Corridor(path, start_progress, corridor_length, vehicle.width)
    for k in range(len(reference_progress)):
        corners = corners_of_boxes(object_boxes[k, :, :5])
        inside = corridor.intersects(corners)
        if not inside.any():
            continue
        along = path.project(corners[inside].reshape(-1, 2)).reshape(-1, 4).min(axis=1)
        ahead = along > start_progress + vehicle.front_length * 0.5
        if ahead.any():
            rear = along[ahead]
            index = np.flatnonzero(inside)[ahead]
            heading_error = object_boxes[k, index, 2] - path.interpolate(rear)[:, 2]
            speed = np.where(static[index], 0.0, np.maximum(object_speed[index] * np.cos(heading_error), 0.0))
            # Distance the pessimistic lead falls behind its constant-velocity forecast by step k.
            t = k * DT
            braking = np.minimum(t, speed / LEAD_DECEL)
            lag = speed * t - (speed * braking - 0.5 * LEAD_DECEL * braking**2)
            limit[k] = (rear - lag).min() - reference_progress[k] - vehicle.front_length - GAP
    return limit


def lateral_limits(
    path: Path, progress: np.ndarray, drivable: callable, resolution: float = 0.25
) -> tuple[np.ndarray, np.ndarray]:
    """Free lateral interval ``(lo, hi)`` ``(K,)`` around the path at ``progress``: the run of offsets
    (left positive) around 0 whose points ``drivable(points (M, 2)) -> (M,) bool`` accepts."""
    offsets = np.arange(-LATERAL_SEARCH, LATERAL_SEARCH + resolution / 2, resolution)
    poses = path.interpolate(progress)
    normal = np.stack([-np.sin(poses[:, 2]), np.cos(poses[:, 2])], axis=-1)
    points = poses[:, None, :2] + offsets[None, :, None] * normal[:, None]
    free = drivable(points.reshape(-1, 2)).reshape(len(progress), len(offsets))
    centre = len(offsets) // 2
    lo = np.full(len(progress), -LATERAL_SEARCH)
    hi = np.full(len(progress), LATERAL_SEARCH)
    for k in range(len(progress)):
        if not free[k, centre]:  # the path itself is off-road here: do not constrain
            continue
        blocked_left = np.flatnonzero(~free[k, centre:])
        blocked_right = np.flatnonzero(~free[k, : centre + 1][::-1])
        if len(blocked_left):
            hi[k] = offsets[centre + blocked_left[0]] - resolution / 2
        if len(blocked_right):
            lo[k] = offsets[centre - blocked_right[0]] + resolution / 2
    return lo, hi


def refine(
    path: Path,
    initial_state: np.ndarray,
    initial_accel: float,
    guess_poses: np.ndarray,
    guess_speed: np.ndarray,
    target_speed: float,
    object_boxes: np.ndarray,
    drivable: callable,
    vehicle: VehicleParameters = PACIFICA,
    weights: MPCWeights | None = None,
    solver: str = "ipopt",
    object_speed: np.ndarray | None = None,
    static: np.ndarray | None = None,
) -> MPCResult:
    """Refine a proposal (``guess_poses`` ``(HORIZON + 1, 3)`` and ``guess_speed``) from
    ``initial_state`` (x, y, heading, v, steering) towards ``target_speed`` on ``path``.

    ``object_boxes`` ``(HORIZON + 1, N, 5+)`` are the forecast boxes per step, ``object_speed`` ``(N,)``
    their speeds (default 0: every object treated as one that may stop at once) and ``static`` ``(N,)``.
    """
    num_objects = object_boxes.shape[1]
    object_speed = (
        np.zeros(num_objects) if object_speed is None else np.asarray(object_speed, dtype=np.float64)
    )
    static = np.ones(num_objects, dtype=bool) if static is None else np.asarray(static, dtype=bool)
    problem = _problem(vehicle, weights or MPCWeights(), solver)
    start = float(path.project(initial_state[:2]))
    headings = np.unwrap(np.concatenate([[initial_state[2]], guess_poses[1:, 2]]))
    guess_x = np.vstack([guess_poses[:, 0], guess_poses[:, 1], headings, guess_speed, np.zeros(HORIZON + 1)])
    guess_x[:, 0] = initial_state
    guess_u = np.vstack([np.diff(guess_speed) / DT, np.zeros(HORIZON)])
    solved = None
    for _ in range(2):  # around the proposal, then around the first solution
        progress = path.project(guess_x[:2].T)
        ref = path.interpolate(progress)
        ref[:, 2] = guess_x[2] + np.angle(np.exp(1j * (ref[:, 2] - guess_x[2])))  # the guess's branch
        lo, hi = lateral_limits(path, progress, drivable)
        front_lo, front_hi = lateral_limits(path, progress + vehicle.front_length, drivable)
        values = {
            "x0": initial_state,
            "a0": float(np.clip(initial_accel, *ACCEL_BOUNDS)),
            "ref": ref.T,
            "v_ref": np.full((1, HORIZON + 1), target_speed),
            "lead_along": lead_limits(path, start, object_boxes, progress, object_speed, static, vehicle)[
                None
            ],
            "lat_lo": lo[None],
            "lat_hi": hi[None],
            "front_lo": front_lo[None],
            "front_hi": front_hi[None],
        }
        solution, success = problem.solve(values, guess_x, guess_u)
        if not success:
            break
        solved = guess_x = solution
        guess_u = np.vstack([np.diff(solution[3]) / DT, np.diff(solution[4]) / DT])
    if solved is None:
        return MPCResult(
            poses=guess_poses.copy(), speed=np.asarray(guess_speed, dtype=np.float64), success=False
        )
    return MPCResult(poses=solved[:3].T.copy(), speed=solved[3].copy(), success=True)


@dataclass(frozen=True, eq=False)
class MPCPlan:
    """``poses`` ``(HORIZON, 3)`` global at 0.1 .. 4.0 s; ``outcome`` is ``"refined"`` (the MPC plan
    was driven), ``"rejected"`` (solved, but less safe than the proposal on the planner's forecast) or
    ``"failed"`` (the solver failed; the proposal is driven). Scores are on the planner's forecast."""

    poses: np.ndarray
    outcome: str
    proposal_score: float
    refined_score: float | None


OUTCOMES = ("refined", "rejected", "failed")
# Per-process tally of outcomes, so a run can report how often the solver fell back.
OUTCOME_COUNTS = dict.fromkeys(OUTCOMES, 0)


def drivable_test(scene) -> callable:
    """``points (M, 2) -> (M,) bool``: inside a ROADBLOCK, INTERSECTION or CARPARK_AREA near the ego."""
    from navsim_lite.geometry.polygons import points_in_polygon
    from navsim_lite.scoring.scoring_scene import ego_centre, map_polygons_near

    drivable_layers = {"ROADBLOCK", "INTERSECTION", "CARPARK_AREA"}
    polygons = [
        p for _, layer, p in map_polygons_near(scene.map, ego_centre(scene)) if layer in drivable_layers
    ]
    boxes = np.array([p.bounds() for p in polygons]).reshape(-1, 4)

    def drivable(points: np.ndarray) -> np.ndarray:
        inside = np.zeros(len(points), dtype=bool)
        lo, hi = points.min(axis=0), points.max(axis=0)
        for polygon, (x0, y0, x1, y1) in zip(polygons, boxes, strict=True):
            if x1 < lo[0] or x0 > hi[0] or y1 < lo[1] or y0 > hi[1]:
                continue
            todo = ~inside
            inside[todo] = points_in_polygon(points[todo], polygon)
        return inside

    return drivable


_SAFETY_COLUMNS = (
    "no_at_fault_collisions",
    "drivable_area_compliance",
    "time_to_collision_within_bound",
    "comfort",
)


def plan_mpc_scene(scene, profile: str = "navsim-v1.1") -> MPCPlan:
    """PDM-Closed's proposals, the best refined by the MPC. The refinement is driven unless, on the
    planner's own forecast (same batch, same scorer), it does worse than the proposal on any of NC, DAC,
    TTC or comfort; it may make less progress, since keeping a safe distance is its point."""
    from navsim_lite.planning.forecasts import red_light_stops
    from navsim_lite.planning.pdm_closed import PROPOSAL_STEPS, plan_scene, simulate_and_score

    base = plan_scene(scene, profile)
    rollout, context, best = base.rollout, base.context, base.chosen
    proposal = rollout.poses[best, : PROPOSAL_STEPS + 1]
    i = scene.current_index
    speed = float(scene.ego.vx[i])
    steering = float(np.arctan(scene.ego.yaw_rate[i] * scene.vehicle.wheel_base / max(speed, 1.0)))
    initial = np.array([*scene.current_pose, speed, np.clip(steering, -MAX_STEER, MAX_STEER)])
    forecast = context.forecast
    stops = red_light_stops(scene, context.route.lane_ids)
    steps = PROPOSAL_STEPS + 1
    boxes = np.concatenate(
        [forecast.boxes[:steps, :, :5], np.broadcast_to(stops, (steps, *stops.shape))], axis=1
    )
    result = refine(
        context.paths[rollout.path_index[best]],
        initial,
        float(scene.ego.ax[i]),
        proposal,
        rollout.speed[best, :steps],
        float(context.target_speeds.max()),
        boxes,
        drivable_test(scene),
        scene.vehicle,
        object_speed=np.concatenate([np.linalg.norm(forecast.velocities[0], axis=-1), np.zeros(len(stops))]),
        static=np.concatenate([forecast.is_static, np.ones(len(stops), dtype=bool)]),
    )
    proposal_score = float(base.scores[best])
    if not result.success:
        OUTCOME_COUNTS["failed"] += 1
        return MPCPlan(proposal[1:].copy(), "failed", proposal_score, None)
    _, scored = simulate_and_score(scene, context, np.stack([proposal, result.poses]), profile)
    scores = np.asarray(scored.score, dtype=np.float64)
    no_worse = all(getattr(scored, column)[1] >= getattr(scored, column)[0] for column in _SAFETY_COLUMNS)
    outcome = "refined" if no_worse else "rejected"
    OUTCOME_COUNTS[outcome] += 1
    poses = result.poses if no_worse else proposal
    return MPCPlan(poses[1:].copy(), outcome, float(scores[0]), float(scores[1]))


def plan_pdm_closed_mpc(scene, profile: str = "navsim-v1.1") -> np.ndarray:
    """``(40, 3)`` global rear-axle poses at 0.1 .. 4.0 s of planner "pdm_closed_mpc"."""
    return plan_mpc_scene(scene, profile).poses
