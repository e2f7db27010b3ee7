"""The ego-status MLP agent: Linear(8, H) - ReLU - Linear(H, H) - ReLU - Linear(H, H) - ReLU -
Linear(H, 3N), trained with an L1 loss on the human trajectory and Adam (NAVSIM's recipe)."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import TYPE_CHECKING

from navsim_lite.agent import FeatureBuilder, TargetBuilder
from navsim_lite.agents.ego_status_mlp.config import EgoStatusMLPConfig
from navsim_lite.agents.ego_status_mlp.features import EgoStatusFeatures, TrajectoryTarget
from navsim_lite.inference.shipped import ShippedModelAgent

if TYPE_CHECKING:  # pragma: no cover
    import torch
    from torch import nn

    from navsim_lite.training.protocol import TrainingSchedule

EGO_STATUS_DIM = 8


class EgoStatusMLPAgent(ShippedModelAgent):
    name = "ego_status_mlp"
    config_class = EgoStatusMLPConfig
    config: EgoStatusMLPConfig

    def build_model(self) -> nn.Sequential:
        from torch import nn

        hidden, outputs = self.config.hidden_dim, self.config.num_poses * 3
        return nn.Sequential(
            nn.Linear(EGO_STATUS_DIM, hidden),
            nn.ReLU(),
            nn.Linear(hidden, hidden),
            nn.ReLU(),
            nn.Linear(hidden, hidden),
            nn.ReLU(),
            nn.Linear(hidden, outputs),
        )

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

    def plan(self, features: Mapping[str, torch.Tensor], noise: None) -> dict[str, torch.Tensor]:
        return self.forward(features)

    def compute_loss(self, features, targets, predictions) -> dict[str, torch.Tensor]:
        from torch import nn

        l1 = nn.functional.l1_loss(predictions["trajectory"], targets["trajectory"])
        return {"loss": l1, "l1": l1.detach()}

    def optimizers(self, schedule: TrainingSchedule) -> torch.optim.Optimizer:
        """NAVSIM's constant-rate Adam rather than the learned agents' shared protocol: this baseline
        reproduces NAVSIM's recipe (the loop still applies the protocol's batch and clipping)."""
        import torch

        return torch.optim.Adam(self.model.parameters(), lr=self.config.learning_rate)
