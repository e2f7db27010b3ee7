"""A fake scorer and misbehaving agents for the runner's unit tests (their logs: `tests.fixtures.roads`).

The fake scorer is injected through `EvaluationConfig.scorer_factory`; it stands in for the metric cache
so that the runner's logic (chunks, failures, resume, workers, seeds) is tested apart from the scorer.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from navsim_lite.agent import Agent, AgentConfig, SensorConfig, Trajectory, numpy_generator
from navsim_lite.scene import Scene


class FakeScorer:
    """Scores a plan by how far it gets compared with 4 s at 10 m/s (EP) and whether it stays within
    2 m of the x axis (DAC); token log-1.0035 raises, to test scoring failures."""

    profile = "fake"
    version = "0"

    def score(self, scene: Scene, trajectory: Trajectory) -> dict:
        if scene.token == "log-1.0035":
            raise RuntimeError("no metric cache entry")
        poses = trajectory.poses
        ep = float(np.clip(poses[-1, 0] / 40.0, 0.0, 1.0))
        dac = float(np.abs(poses[:, 1]).max() <= 2.0)
        score = dac * (5 * ep + 5 * 1.0 + 2 * 1.0) / 12
        return {
            "no_at_fault_collisions": 1.0,
            "drivable_area_compliance": dac,
            "driving_direction_compliance": 1.0,
            "time_to_collision_within_bound": 1.0,
            "ego_progress": ep,
            "comfort": 1.0,
            "score": score,
            "ep_explanation": f"reached x = {poses[-1, 0]:.2f} m",
        }


def fake_scorer_factory() -> FakeScorer:
    return FakeScorer()


@dataclass
class NoisyConfig(AgentConfig):
    lateral_noise: float = 1.5
    fail_on: str = ""  # tokens containing this raise
    fail_whole_batch: bool = False


class NoisyAgent(Agent):
    """Stochastic: constant velocity plus seeded lateral noise; raises on chosen tokens."""

    name = "noisy"
    config_class = NoisyConfig
    stochastic = True

    def compute_trajectory(self, agent_inputs, scenes=None, seeds: Sequence[int] | None = None):
        plans = []
        for agent_input, seed in zip(agent_inputs, seeds, strict=True):
            if self.config.fail_on and self.config.fail_on in agent_input.token:
                raise ValueError(f"cannot plan {agent_input.token}")
            rng = numpy_generator(seed)
            speed = float(np.linalg.norm(agent_input.current.velocity))
            poses = np.zeros((8, 3))
            poses[:, 0] = speed * 0.5 * np.arange(1, 9)
            poses[:, 1] = rng.normal(0.0, self.config.lateral_noise, 8)
            plans.append(Trajectory(poses))
        return plans


class WrongShapeAgent(Agent):
    name = "wrong_shape"

    def compute_trajectory(self, agent_inputs, scenes=None, seeds=None):
        return [np.zeros((8, 3)) for _ in agent_inputs]


@dataclass
class SlowConfig(NoisyConfig):
    seconds_per_token: float = 0.05


class SlowAgent(NoisyAgent):
    """`NoisyAgent` that takes its time, so that a test can kill a run half-way."""

    name = "slow"
    config_class = SlowConfig

    def compute_trajectory(self, agent_inputs, scenes=None, seeds=None):
        import time

        time.sleep(self.config.seconds_per_token * len(agent_inputs))
        return super().compute_trajectory(agent_inputs, scenes, seeds)


@dataclass
class HostileConfig(NoisyConfig):
    misbehave_on: str = ""  # tokens containing this get `action`:
    # exit (os._exit(3)), segfault, hang (sleeps an hour), system_exit, keyboard_interrupt, or nan_after
    # (writes NaN into a plan it has built)
    action: str = "exit"


class HostileAgent(NoisyAgent):
    """`NoisyAgent` that misbehaves the way foreign plugin code can, on the tokens its config names."""

    name = "hostile"
    config_class = HostileConfig

    def compute_trajectory(self, agent_inputs, scenes=None, seeds=None):
        import ctypes
        import os
        import time

        plans = super().compute_trajectory(agent_inputs, scenes, seeds)
        for agent_input, plan in zip(agent_inputs, plans, strict=True):
            if not (self.config.misbehave_on and self.config.misbehave_on in agent_input.token):
                continue
            action = self.config.action
            if action == "exit":
                os._exit(3)
            if action == "segfault":
                ctypes.string_at(0)
            if action == "hang":
                time.sleep(3600)
            if action == "system_exit":
                raise SystemExit(4)
            if action == "keyboard_interrupt":
                raise KeyboardInterrupt
            if action == "nan_after":
                plan.poses[2, 1] = float("nan")
        return plans


class FailingInitAgent(NoisyAgent):
    """A plugin whose initialize() raises: the CLI must say so in one line."""

    name = "failing_init"

    def initialize(self, checkpoint=None):
        raise RuntimeError("no weights today")


# What `SensorSpyAgent`s saw, in order: (token, sensor refs, frames loaded or the error) per agent input.
SENSORS_SEEN: list[tuple[str, object, object]] = []


class SensorSpyAgent(NoisyAgent):
    """Declares no sensors (the default `SensorConfig`); records what it is given and what loading gives."""

    name = "sensor_spy"

    def compute_trajectory(self, agent_inputs, scenes=None, seeds=None):
        from navsim_lite.errors import InputError
        from navsim_lite.sensors import load_sensors

        for agent_input in agent_inputs:
            try:
                loaded = load_sensors(agent_input)
            except InputError as error:
                loaded = error
            SENSORS_SEEN.append((agent_input.token, agent_input.sensors, loaded))
        return super().compute_trajectory(agent_inputs, scenes, seeds)


class LidarSpyAgent(SensorSpyAgent):
    """`SensorSpyAgent` that declares the current LiDAR sweep."""

    name = "lidar_spy"
    sensors = SensorConfig(lidar=True, history_frames=(3,))
