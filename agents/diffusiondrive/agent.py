"""The tiny DiffusionDrive agent: 20 scored modes denoised from train-split anchors; the top-scoring one is
driven (agents.md §4, §8.4)."""

from __future__ import annotations

from collections.abc import Mapping
from typing import TYPE_CHECKING

from navsim_lite.agents.diffusiondrive.config import DiffusionDriveConfig
from navsim_lite.agents.perception.learned import LearnedAgent
from navsim_lite.errors import InputError

if TYPE_CHECKING:  # pragma: no cover
    import torch

    from navsim_lite.agents.diffusiondrive.model import DiffusionDriveModel


class DiffusionDriveAgent(LearnedAgent):
    name = "diffusiondrive"
    config_class = DiffusionDriveConfig
    config: DiffusionDriveConfig
    stochastic = True
    model: DiffusionDriveModel

    def build_model(self) -> DiffusionDriveModel:
        from navsim_lite.agents.diffusiondrive.model import DiffusionDriveModel

        return DiffusionDriveModel(self.config)

    def compute_loss(
        self,
        features: Mapping[str, torch.Tensor],
        targets: Mapping[str, torch.Tensor],
        predictions: Mapping[str, torch.Tensor],
    ) -> dict[str, torch.Tensor]:
        from navsim_lite.agents.diffusiondrive.loss import diffusiondrive_loss

        head = self.model.head
        if not bool(head.statistics_fitted):
            raise InputError(
                "diffusiondrive: anchors and normalisation are not fitted; call fit_data_statistics with the "
                "train split's trajectories (navsim-lite train does) or load a checkpoint"
            )
        return diffusiondrive_loss(targets, predictions, head.anchors, self.config)
