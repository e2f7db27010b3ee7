"""The ego-status MLP agent: Linear(8, H) - ReLU - Linear(H, H) - ReLU - Linear(H, H) - ReLU -
Linear(H, 3N), trained with an L1 loss on the human trajectory and Adam (NAVSIM's recipe)."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path

import torch
from torch import nn

from navsim_lite.agent import Agent, FeatureBuilder, TargetBuilder
from navsim_lite.agents.ego_status_mlp.config import EgoStatusMLPConfig
from navsim_lite.agents.ego_status_mlp.features import EgoStatusFeatures, TrajectoryTarget
from navsim_lite.training.protocol import TrainingSchedule

SHIPPED_CHECKPOINT = Path(__file__).with_name("checkpoint.pt")
EGO_STATUS_DIM = 8


def build_mlp(hidden_dim: int, num_poses: int) -> nn.Sequential:
    return nn.Sequential(
        nn.Linear(EGO_STATUS_DIM, hidden_dim),
        nn.ReLU(),
        nn.Linear(hidden_dim, hidden_dim),
        nn.ReLU(),
        nn.Linear(hidden_dim, hidden_dim),
        nn.ReLU(),
        nn.Linear(hidden_dim, num_poses * 3),
    )


class EgoStatusMLPAgent(Agent):
    name = "ego_status_mlp"
    config_class = EgoStatusMLPConfig
    config: EgoStatusMLPConfig

    def __init__(self, config: EgoStatusMLPConfig | None = None):
        super().__init__(config)
        self.model = build_mlp(self.config.hidden_dim, self.config.num_poses)

    def initialize(self, checkpoint: Path | None = None) -> None:
        if checkpoint is None and self.config.use_shipped_checkpoint and SHIPPED_CHECKPOINT.is_file():
            checkpoint = SHIPPED_CHECKPOINT
        super().initialize(checkpoint)

    def feature_builders(self) -> list[FeatureBuilder]:
        return [EgoStatusFeatures()]

    def target_builders(self) -> list[TargetBuilder]:
        return [TrajectoryTarget(self.config.num_poses, self.config.interval_s)]

    def forward(
        self,
        features: Mapping[str, torch.Tensor],
        targets: Mapping[str, torch.Tensor] | None = None,
        generators: Sequence[torch.Generator] | None = None,
    ) -> dict[str, torch.Tensor]:
        out = self.model(features["ego_status"])
        return {"trajectory": out.reshape(-1, self.config.num_poses, 3)}

    def compute_loss(self, features, targets, predictions) -> dict[str, torch.Tensor]:
        l1 = nn.functional.l1_loss(predictions["trajectory"], targets["trajectory"])
        return {"loss": l1, "l1": l1.detach()}

    def optimizers(self, schedule: TrainingSchedule) -> torch.optim.Optimizer:
        """NAVSIM's constant-rate Adam rather than the learned agents' shared protocol: this baseline
        reproduces NAVSIM's recipe (the loop still applies the protocol's batch and clipping)."""
        return torch.optim.Adam(self.model.parameters(), lr=self.config.learning_rate)
