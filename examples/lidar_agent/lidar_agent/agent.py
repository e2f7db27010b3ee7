"""A LiDAR agent: drives on along the arc it is turning on, and brakes for the nearest LiDAR return in the
corridor that arc sweeps.

Frames (the ego frame of the current tick, rear axle on the ground): x forward, y left, z up, heading
counter-clockwise from x. Plans, ego statuses and LiDAR points all come in that frame.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from navsim_lite.agent import Agent, AgentConfig, SensorConfig, Trajectory
from navsim_lite.scene import AgentInput, Scene

NUM_POSES, INTERVAL_S = 8, 0.5  # NAVSIM's plan: 4 s at 0.5 s


@dataclass
class LidarBrakeConfig(AgentConfig):
    corridor_half_width: float = 1.3  # m either side of the arc the ego drives on
    min_height: float = 0.3  # m above the ground: lower returns are the road itself
    max_height: float = 2.5  # m: higher returns (tree tops, signs) do not block the ego
    front_overhang: float = 4.05  # m from the rear axle to the front bumper (the default Pacifica)
    standstill_gap: float = 3.0  # m left between the bumper and the obstacle when stopped
    max_deceleration: float = 4.0  # m/s^2


class LidarBrakeAgent(Agent):
    name = "lidar_brake"
    config_class = LidarBrakeConfig
    # Declares what it reads: the runner's feature cache and the docs go by it; the sweep itself is
    # loaded in compute_trajectory with navsim_lite.sensors.load_sensors.
    sensors = SensorConfig(lidar=True, history_frames=(3,))
    config: LidarBrakeConfig

    def compute_trajectory(
        self,
        agent_inputs: Sequence[AgentInput],
        scenes: Sequence[Scene] | None = None,
        seeds: Sequence[int] | None = None,
    ) -> list[Trajectory]:
        from navsim_lite.sensors import load_sensors

        plans = []
        for agent_input in agent_inputs:
            (frame,) = load_sensors(agent_input, history=[-1], camera=False, lidar=True)
            plans.append(self.plan(agent_input, frame.lidar.xyz))
        return plans

    def plan(self, agent_input: AgentInput, points: np.ndarray) -> Trajectory:
        """The plan for one token from its ego statuses and the current sweep ``points (N, 3)``."""
        config = self.config
        current, previous = agent_input.ego_statuses[-1], agent_input.ego_statuses[-2]
        speed = float(current.velocity[0])
        # previous.pose is in the current frame: its heading is minus what the ego turned in 0.5 s
        yaw_rate = -float(previous.pose[2]) / INTERVAL_S
        curvature = yaw_rate / speed if speed > 1.0 else 0.0
        free = self.free_distance(points, curvature)
        times = INTERVAL_S * np.arange(1, NUM_POSES + 1)
        distance = speed * times  # nothing in the way within the horizon: keep the speed
        if free <= 0.0:
            distance = np.zeros_like(times)  # already too close: stay
        elif distance[-1] > free:
            # brake evenly so as to stop at the free distance (harder, up to max_deceleration, when late)
            deceleration = min(speed**2 / (2.0 * free), config.max_deceleration)
            t = np.minimum(times, speed / deceleration)
            distance = np.minimum(speed * t - 0.5 * deceleration * t**2, free)
        return Trajectory(_arc_poses(distance, curvature), INTERVAL_S)

    def free_distance(self, points: np.ndarray, curvature: float) -> float:
        """Arc length the rear axle may travel before the bumper is ``standstill_gap`` from the nearest
        return inside the corridor (inf where the corridor is empty)."""
        config = self.config
        high = points[(points[:, 2] > config.min_height) & (points[:, 2] < config.max_height)]
        x, y = high[:, 0].astype(np.float64), high[:, 1].astype(np.float64)
        if abs(curvature) < 1e-4:
            along, off = x, y
        else:  # distance from the arc's centre (0, 1/k) gives the offset; the angle gives the arc length
            radius = 1.0 / curvature
            off = np.sign(radius) * (abs(radius) - np.hypot(x, y - radius))
            along = np.arctan2(x, np.sign(radius) * (radius - y)) * abs(radius)
        ahead = (along > config.front_overhang) & (np.abs(off) < config.corridor_half_width)
        if not ahead.any():
            return np.inf
        return float(along[ahead].min() - config.front_overhang - config.standstill_gap)


def _arc_poses(distance: np.ndarray, curvature: float) -> np.ndarray:
    """Poses ``(N, 3)`` at arc lengths ``distance`` along the circle of ``curvature`` (left turns > 0)."""
    heading = curvature * distance
    if abs(curvature) < 1e-4:
        x, y = distance, np.zeros_like(distance)
    else:
        x, y = np.sin(heading) / curvature, (1.0 - np.cos(heading)) / curvature
    return np.stack([x, y, heading], axis=-1)
