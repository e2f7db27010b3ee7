"""Small in-memory logs, a fake scorer and misbehaving agents for the runner's unit tests.

The fake scorer is injected through `EvaluationConfig.scorer_factory`; it stands in for the metric cache
so that the runner's logic (chunks, failures, resume, workers, seeds) is tested apart from the scorer.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from navsim_lite.agent import Agent, AgentConfig, SensorConfig, Trajectory, numpy_generator
from navsim_lite.scene import EgoStates, Log, LogMetadata, Map, Scene, Tracks, TrafficLights

NUM_TICKS = 100  # 8 tokens per log


def straight_log(name: str, speed: float, num_ticks: int = NUM_TICKS, command: int = 1) -> Log:
    """Ego driving along +x at ``speed`` m/s, empty map and no traffic."""
    t = np.arange(num_ticks) * 0.1
    zeros = np.zeros(num_ticks)
    ego = EgoStates(
        x=speed * t,
        y=zeros,
        heading=zeros,
        vx=np.full(num_ticks, speed),
        vy=zeros,
        ax=zeros,
        ay=zeros,
        yaw_rate=zeros,
        steering=zeros,
    )
    return Log(
        name=name,
        timestamps_us=np.arange(num_ticks, dtype=np.int64) * 100_000,
        map=Map.build(name, [], []),
        ego=ego,
        tracks=_one_parked_car(num_ticks),
        traffic_lights=TrafficLights(["unused"], np.full((num_ticks, 1), 3)),  # .empty() fails on numpy 2
        route_roadblock_ids=(),
        driving_command=np.full(num_ticks, command),
        metadata=LogMetadata(source="test"),
    )


def _one_parked_car(num_ticks: int) -> Tracks:
    """A car parked 30 m to the side (``Tracks.empty`` cannot build zero objects yet)."""
    full = np.ones((num_ticks, 1))
    return Tracks(
        tokens=["parked"],
        types=[0],
        x=0 * full,
        y=30 * full,
        heading=0 * full,
        vx=0 * full,
        vy=0 * full,
        length=4.5 * full,
        width=1.9 * full,
        height=1.6 * full,
        valid=full.astype(bool),
    )


def make_logs() -> list[Log]:
    return [straight_log(f"log-{i}", speed) for i, speed in enumerate([0.0, 3.0, 8.0, 12.5])]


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


def write_scene_dir(root: Path, splits: tuple[str, str, str] = ("test", "test", "train")) -> Path:
    """Three fixture logs road-a, road-b, road-c (5 tokens each) as .mcap under ``root``, with a split index
    that puts each log in the split ``splits`` names for it."""
    from navsim_lite.io import SceneSet, write_log
    from tests.fixtures.logs import straight_road_log

    scene_set = SceneSet.create(root)
    tokens: dict[str, list[str]] = {split: [] for split in splits}
    for seed, (name, split) in enumerate(zip(("road-a", "road-b", "road-c"), splits, strict=True)):
        log = straight_road_log(name=name, num_ticks=90, seed=seed)
        scene_set.add_log(name, write_log(log, root / f"{name}.mcap"))
        tokens[split] += log.tokens()
    for split, split_tokens in tokens.items():
        scene_set.set_split(split, split_tokens)
    scene_set.write_index()
    return root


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
