"""Tiny perception configurations and random batches of the feature and target contract, for fast tests
of the learned agents (the input sizes stay the real ones; only the widths shrink)."""

from __future__ import annotations

import dataclasses

import numpy as np
import torch

from navsim_lite.agent import torch_generator
from navsim_lite.agents.perception.config import PerceptionConfig

TINY_PERCEPTION = dict(
    channels=(8, 8, 8, 8),
    norm_groups=4,
    fusion_heads=2,
    topdown_channels=4,
    d_model=16,
    decoder_heads=2,
    decoder_ffn=32,
    decoder_layers=1,
)


def tiny_perception_config(**overrides) -> PerceptionConfig:
    return dataclasses.replace(PerceptionConfig(), **{**TINY_PERCEPTION, **overrides})


def random_features(batch: int, config: PerceptionConfig, seed: int = 0) -> dict[str, torch.Tensor]:
    rng = np.random.default_rng(seed)
    features = {
        "camera": rng.integers(0, 256, (batch, 3, 64, 256)),
        "lidar_bev": rng.integers(0, 6, (batch, 1, *config.lidar_size)) / 5,
        "status": rng.normal(size=(batch, config.status_dim)),
    }
    return {key: torch.as_tensor(value, dtype=torch.float32) for key, value in features.items()}


def random_targets(batch: int, config: PerceptionConfig, seed: int = 0) -> dict[str, torch.Tensor]:
    rng = np.random.default_rng(seed + 1)
    valid = np.zeros((batch, config.num_agents))
    for sample, count in enumerate(rng.integers(0, 8, batch)):
        valid[sample, :count] = 1
    boxes = np.concatenate(
        [rng.uniform(-30, 30, (batch, config.num_agents, 2)), rng.uniform(-3, 3, (batch, config.num_agents, 1)),
         rng.uniform(1.5, 5, (batch, config.num_agents, 2))], axis=-1,
    ) * valid[..., None]  # fmt: skip
    targets = {
        "trajectory": np.cumsum(rng.uniform(0, 3, (batch, 8, 3)), axis=1) * [1.0, 0.1, 0.01],
        "agent_boxes": boxes,
        "agent_valid": valid,
        "bev_semantic": rng.integers(0, config.bev_classes, (batch, *config.bev_semantic_size)),
    }
    return {key: torch.as_tensor(value, dtype=torch.float32) for key, value in targets.items()}


def train_trajectories(count: int = 200, seed: int = 0) -> np.ndarray:
    """Train-split-like futures for fitting data statistics. Constant-speed, constant-yaw-rate futures ``(N, 8, 3)``: a fan of speeds (0-15 m/s) and turns."""
    rng = np.random.default_rng(seed)
    speed, yaw_rate = rng.uniform(0, 15, count)[:, None], rng.uniform(-0.3, 0.3, count)[:, None]
    t = 0.5 * np.arange(1, 9)
    heading = yaw_rate * t
    return np.stack([speed * t * np.cos(heading), speed * t * np.sin(heading), heading], axis=-1)


def seeded(seeds) -> list:
    return [torch_generator(s) for s in seeds]


def infer(agent, features, seeds) -> dict:
    agent.model.eval()
    with torch.no_grad():
        return agent.forward(features, generators=seeded(seeds))


def fitted(agent_class, config):
    """An agent of ``config`` (seeded initialisation) with its data statistics fitted on
    `train_trajectories`."""
    torch.manual_seed(0)
    agent = agent_class(config)
    agent.fit_data_statistics(train_trajectories())
    return agent
