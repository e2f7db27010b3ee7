"""The tiny TransFuser agent: a deterministic L1-regressed plan from the ego query (agents.md §8.3)."""

from __future__ import annotations

from collections.abc import Mapping
from typing import TYPE_CHECKING

from navsim_lite.agents.perception.learned import LearnedAgent
from navsim_lite.agents.transfuser.config import TransfuserConfig

if TYPE_CHECKING:  # pragma: no cover
    import torch

    from navsim_lite.agents.transfuser.model import TransfuserModel


class TransfuserAgent(LearnedAgent):
    name = "transfuser"
    config_class = TransfuserConfig
    config: TransfuserConfig

    def build_model(self) -> TransfuserModel:
        from navsim_lite.agents.transfuser.model import TransfuserModel

        return TransfuserModel(self.config)

    def compute_loss(
        self,
        features: Mapping[str, torch.Tensor],
        targets: Mapping[str, torch.Tensor],
        predictions: Mapping[str, torch.Tensor],
    ) -> dict[str, torch.Tensor]:
        from navsim_lite.agents.transfuser.loss import transfuser_loss

        return transfuser_loss(targets, predictions, self.config)
