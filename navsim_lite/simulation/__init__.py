"""Non-reactive simulation of planned trajectories: NAVSIM's interpolation to 41 reference poses, the
batched LQR tracker and the kinematic bicycle model (pdm-score.md §1). Works on plain arrays; never
imports the metrics."""

from navsim_lite.simulation.profiles import PROFILES, SimulationProfile, check_profile, get_profile
from navsim_lite.simulation.simulator import simulate
from navsim_lite.simulation.state import NUM_STATES, StateIndex, initial_state_array
from navsim_lite.simulation.trajectory import (
    NUM_REFERENCE_POSES,
    REFERENCE_INTERVAL_S,
    global_poses_to_reference,
    plan_to_reference,
    validate_plans,
)

__all__ = [
    "NUM_REFERENCE_POSES",
    "NUM_STATES",
    "PROFILES",
    "REFERENCE_INTERVAL_S",
    "SimulationProfile",
    "StateIndex",
    "check_profile",
    "get_profile",
    "global_poses_to_reference",
    "initial_state_array",
    "plan_to_reference",
    "simulate",
    "validate_plans",
]
