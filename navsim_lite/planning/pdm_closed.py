"""PDM-Closed, the privileged reference planner whose progress normalises EP (pdm-score.md §4).

One call plans one scene: correct the route, find the starting lane and the centreline, roll out
15 IDM proposals (centreline and ±1 m offsets × 5 target speeds), forecast the current frame's
objects at constant velocity, simulate every proposal with the scorer's LQR + bicycle and score it
against that forecast, take the argmax and return its 5 s path-following poses.

Profiles: ``navsim-v1.1`` reproduces NAVSIM (the first IDM step brakes for the zero-initialised
phantom leader, no emergency brake); ``corrected`` refreshes the leader before the first step and
brakes when the chosen proposal's first at-fault collision with the forecast comes within 2 s at an
ego speed of at most 5 m/s (tuplan_garage's emergency brake).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from navsim_lite.geometry.polylines import Path
from navsim_lite.planning.forecasts import (
    ObjectFrames,
    constant_velocity_forecast,
    recorded_stop_boxes,
    red_light_stops,
)
from navsim_lite.planning.idm import IDMParameters, Rollout, rollout_proposals
from navsim_lite.planning.route import Route, scene_route, speed_limit
from navsim_lite.scene.map import Lane
from navsim_lite.scene.scene import Scene
from navsim_lite.scoring.scoring_scene import ScoringScene, build_scoring_scene
from navsim_lite.simulation.profiles import check_profile

NUM_POSES = 50  # the reference is 5 s at 0.1 s
PROPOSAL_STEPS = 40  # proposals are simulated and scored over 4 s
DT = 0.1


@dataclass(frozen=True)
class PDMClosedConfig:
    lateral_offsets: tuple[float, ...] = (-1.0, 1.0)
    speed_fractions: tuple[float, ...] = (0.2, 0.4, 0.6, 0.8, 1.0)
    idm: IDMParameters = IDMParameters()
    brake_time_s: float = 2.0  # corrected profile: emergency brake thresholds
    brake_max_speed: float = 5.0
    brake_decel: float = 3.0


@dataclass(frozen=True, eq=False)
class PlannerContext:
    """What PDM-Closed knows about one scene: route, starting lane, centreline, forecast and the
    scoring scene built on that forecast."""

    route: Route
    start_lane: Lane
    centerline: Path
    paths: list[Path]
    target_speeds: np.ndarray
    forecast: ObjectFrames
    scoring_scene: ScoringScene  # over the forecast


@dataclass(frozen=True, eq=False)
class PDMClosedPlan:
    """The chosen plan: ``trajectory`` ``(51, 3)`` global at 0, 0.1 .. 5.0 s (index 0 is the ego projected
    onto the path, as NAVSIM's reference starts); ``rollout`` and ``scores`` of all proposals; ``chosen``
    index; ``braked`` when the corrected profile's emergency brake fired."""

    trajectory: np.ndarray
    rollout: Rollout
    scores: np.ndarray
    chosen: int
    braked: bool
    context: PlannerContext

    @property
    def poses(self) -> np.ndarray:
        """``(50, 3)`` global poses at 0.1 .. 5.0 s."""
        return self.trajectory[1:]


def planner_context(scene: Scene, config: PDMClosedConfig | None = None) -> PlannerContext:
    config = config or PDMClosedConfig()
    route, lane, line = scene_route(scene)
    paths = [line] + [line.offset(offset) for offset in config.lateral_offsets]
    target_speeds = np.asarray(config.speed_fractions) * speed_limit(lane)
    forecast = constant_velocity_forecast(scene, num_steps=NUM_POSES + 1)
    # PDM-Closed scores its proposals against its own forecast
    scoring_scene = build_scoring_scene(scene, route.lane_ids, line.poses, forecast)
    return PlannerContext(route, lane, line, paths, target_speeds, forecast, scoring_scene)


def simulate_and_score(scene: Scene, context: PlannerContext, reference: np.ndarray, profile: str):
    """Simulate global reference poses ``(P, 41, 3)`` from the real ego state and score them against
    the forecast with batch semantics (EP normalised over the batch). Returns (states, ScoreResult)."""
    from navsim_lite.scoring import score_states
    from navsim_lite.simulation import simulate

    states = simulate(initial_state(scene), reference, profile=profile)
    return states, score_states(context.scoring_scene, states, profile=profile, semantics="batch")


def initial_state(scene: Scene) -> np.ndarray:
    """The simulator's ``(11,)`` initial state from the scene's current ego status."""
    from navsim_lite.simulation import initial_state_array

    i = scene.current_index
    return initial_state_array(
        scene.current_pose, [scene.ego.vx[i], scene.ego.vy[i]], [scene.ego.ax[i], scene.ego.ay[i]]
    )


def _braking_poses(path: Path, start: float, speed: float, decel: float) -> np.ndarray:
    """Poses ``(51, 3)`` decelerating to a stop along ``path`` from arc length ``start``."""
    t = np.arange(NUM_POSES + 1) * DT
    stop_time = max(speed, 0.0) / decel
    t_moving = np.minimum(t, stop_time)
    return path.interpolate(start + speed * t_moving - 0.5 * decel * t_moving**2)


def plan_scene(
    scene: Scene,
    profile: str = "navsim-v1.1",
    config: PDMClosedConfig | None = None,
    recorded_stops: bool = False,
) -> PDMClosedPlan:
    """Plan one scene with PDM-Closed; see the module docstring for the profiles. ``recorded_stops``
    (the metric cache's EP reference only): also stop at the log's stop lines where the recorded human
    waits with nothing recorded ahead (`recorded_stop_boxes`); they come from the human's future, so an
    agent planning with PDM-Closed never sees them."""
    check_profile(profile)
    config = config or PDMClosedConfig()
    context = planner_context(scene, config)
    i = scene.current_index
    ego_speed = float(scene.ego.vx[i])
    rollout = rollout_proposals(
        context.paths,
        context.target_speeds,
        scene.current_pose,
        ego_speed,
        context.forecast,
        num_steps=NUM_POSES,
        phantom_first_leader=profile == "navsim-v1.1",
        params=config.idm,
        vehicle=scene.vehicle,
        stop_boxes=np.concatenate(
            [
                red_light_stops(scene, context.route.lane_ids),
                recorded_stop_boxes(scene) if recorded_stops else np.zeros((0, 5)),
            ]
        ),
    )
    _, result = simulate_and_score(scene, context, rollout.poses[:, : PROPOSAL_STEPS + 1], profile)
    scores = np.asarray(result.score, dtype=np.float64)
    chosen = int(np.argmax(scores))  # the first maximum: ties go to the centreline, slowest speed
    trajectory = rollout.poses[chosen]
    braked = False
    if profile == "corrected":
        time_to_collision = float(result.time_to_at_fault_collision_s[chosen])
        if time_to_collision <= config.brake_time_s and ego_speed <= config.brake_max_speed:
            path = context.paths[rollout.path_index[chosen]]
            trajectory = _braking_poses(path, rollout.progress[chosen, 0], ego_speed, config.brake_decel)
            braked = True
    return PDMClosedPlan(trajectory.copy(), rollout, scores, chosen, braked, context)


def plan_pdm_closed(scene: Scene, profile: str = "navsim-v1.1") -> np.ndarray:
    """PDM-Closed's reference trajectory: ``(50, 3)`` global rear-axle poses at 0.1 .. 5.0 s."""
    return plan_scene(scene, profile).poses
