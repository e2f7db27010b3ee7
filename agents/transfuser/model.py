"""TransfuserModel: `Perception` and an MLP from the ego query to 8 poses (x, y free, heading tanh·π)."""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence

import torch
from torch import nn

from navsim_lite.agent import NUM_POSES
from navsim_lite.agents.perception.decoder import Perception
from navsim_lite.agents.transfuser.config import TransfuserConfig


class TransfuserModel(nn.Module):
    def __init__(self, config: TransfuserConfig):
        super().__init__()
        self.perception = Perception(config.perception)
        self.trajectory_head = nn.Sequential(
            nn.Linear(config.perception.d_model, config.trajectory_hidden),
            nn.ReLU(),
            nn.Linear(config.trajectory_hidden, 3 * NUM_POSES),
        )

    def forward(
        self,
        features: Mapping[str, torch.Tensor],
        targets: Mapping[str, torch.Tensor] | None = None,
        generators: Sequence[torch.Generator] | None = None,
    ) -> dict[str, torch.Tensor]:
        """``{"trajectory": (B, 8, 3), **PerceptionOutput}``; deterministic, so targets and generators are
        not read."""
        perception = self.perception(features)
        poses = self.trajectory_head(perception["ego_query"]).unflatten(-1, (NUM_POSES, 3))
        trajectory = torch.cat([poses[..., :2], poses[..., 2:].tanh() * math.pi], dim=-1)
        return {"trajectory": trajectory, **perception}

    def plan(self, features: Mapping[str, torch.Tensor], noise: None = None) -> dict[str, torch.Tensor]:
        """The plan alone (what eval drives; the ONNX export's graph); deterministic, so no noise."""
        return {"trajectory": self(features)["trajectory"]}

    start_noise_draws = None
