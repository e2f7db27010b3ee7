"""A tiny learned agent that exercises every hook the training loop calls, and a scene folder for it.

`TinyAgent` uses the protocol's optimiser (the `Agent.optimizers` default), draws training noise from
the per-sample generators, freezes its first layer from a chosen epoch on (as DiffE2E freezes its trunk
in stage 2), and stores the train split's mean trajectory in a buffer (as the diffusion agents fit their
normalisation). Subprocess tests name it ``tests.training.helpers:TinyAgent``.
"""

from __future__ import annotations

import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch
from torch import nn

from navsim_lite.agent import Agent, AgentConfig, FeatureBuilder, TargetBuilder
from navsim_lite.agents.ego_status_mlp.features import EgoStatusFeatures, TrajectoryTarget
from tests.fixtures.roads import write_scene_dir

TINY_AGENT = "tests.training.helpers:TinyAgent"


@dataclass
class TinyConfig(AgentConfig):
    hidden_dim: int = 16
    input_noise: float = 0.1  # training noise on the status, drawn from the per-sample generators
    freeze_from_epoch: int = -1  # freeze the first layer from this epoch on (-1: never)
    step_sleep_s: float = 0.0  # slows training down so that a test can kill it half-way


class TinyAgent(Agent):
    name = "tiny"
    config_class = TinyConfig
    config: TinyConfig
    stochastic = True
    fitted: list[int] = []  # one entry per fit_data_statistics call in this process

    def __init__(self, config: TinyConfig | None = None):
        super().__init__(config)
        hidden = self.config.hidden_dim
        self.model = nn.Sequential(nn.Linear(8, hidden), nn.ReLU(), nn.Linear(hidden, 24))
        self.model.register_buffer("mean_trajectory", torch.zeros(8, 3))

    def feature_builders(self) -> list[FeatureBuilder]:
        return [EgoStatusFeatures()]

    def target_builders(self) -> list[TargetBuilder]:
        return [TrajectoryTarget()]

    def forward(
        self,
        features: Mapping[str, torch.Tensor],
        targets: Mapping[str, torch.Tensor] | None = None,
        generators: Sequence[torch.Generator] | None = None,
    ) -> dict[str, torch.Tensor]:
        status = features["ego_status"]
        if targets is not None and self.config.input_noise:
            noise = torch.stack([torch.randn(status.shape[1], generator=g) for g in generators])
            status = status + self.config.input_noise * noise
        if self.model.training and self.config.step_sleep_s:
            time.sleep(self.config.step_sleep_s)
        offsets = self.model(status).reshape(-1, 8, 3)
        return {"trajectory": self.model.mean_trajectory + offsets}

    def compute_loss(self, features, targets, predictions) -> dict[str, torch.Tensor]:
        error = predictions["trajectory"] - targets["trajectory"]
        l1 = error.abs().mean()
        heading = error[..., 2].abs().mean()
        return {"loss": l1 + heading, "l1": l1.detach(), "heading": heading.detach()}

    def on_epoch_start(self, epoch: int, num_epochs: int) -> None:
        frozen = 0 <= self.config.freeze_from_epoch <= epoch
        self.model[0].requires_grad_(not frozen)

    def fit_data_statistics(self, trajectories: np.ndarray) -> None:
        TinyAgent.fitted.append(len(trajectories))
        self.model.mean_trajectory.copy_(torch.from_numpy(trajectories.mean(axis=0)))


def write_training_scenes(root: Path) -> Path:
    """Fixture logs as .mcap with a split index: train = road-a, road-b (10 tokens), val = road-c (5)."""
    return write_scene_dir(root, ("train", "train", "val"))
