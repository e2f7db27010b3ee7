"""The DiffE2E agent: `DiffE2EModel` behind the `LearnedAgent` hooks, and the two training stages.

Stages (paper §4.1; `DiffE2EConfig.training_stages`): with E epochs, epochs ``[0, E // 2)`` train the
perception trunk on its auxiliary losses alone and epochs ``[E // 2, E)`` the planning head on its losses
alone, the trunk frozen (no gradients, eval mode); the terms that are not minimised are still reported.
`on_epoch_start` switches them, so a resumed run lands in the right stage.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import TYPE_CHECKING, Literal

from navsim_lite.agents.diffe2e.config import DiffE2EConfig
from navsim_lite.agents.perception.learned import LearnedAgent

if TYPE_CHECKING:  # pragma: no cover
    import torch

    from navsim_lite.agents.diffe2e.model import DiffE2EModel

Stage = Literal["perception", "planning", "joint"]


class DiffE2EAgent(LearnedAgent):
    name = "diffe2e"
    config_class = DiffE2EConfig
    config: DiffE2EConfig
    model: DiffE2EModel
    stochastic = True

    def __init__(self, config: DiffE2EConfig | None = None):
        super().__init__(config)
        self.stage: Stage = "joint" if self.config.training_stages == "one_stage" else "perception"

    def build_model(self) -> DiffE2EModel:
        from navsim_lite.agents.diffe2e.model import DiffE2EModel

        return DiffE2EModel(self.config)

    def on_epoch_start(self, epoch: int, num_epochs: int) -> None:
        if self.config.training_stages == "one_stage":
            return
        if epoch < num_epochs // 2:
            self.stage = "perception"
        else:
            self.stage = "planning" if self.config.training_stages == "two_stage" else "joint"
        self.model.freeze_perception(self.stage == "planning")

    def compute_loss(
        self,
        features: Mapping[str, torch.Tensor],
        targets: Mapping[str, torch.Tensor],
        predictions: Mapping[str, torch.Tensor],
    ) -> dict[str, torch.Tensor]:
        """``loss`` (what this stage minimises) and every weighted term, detached: ``trajectory``,
        ``speed_class``, ``speed``, ``planning`` and the perception terms."""
        from navsim_lite.agents.diffe2e.loss import planning_losses
        from navsim_lite.agents.perception.loss import perception_losses

        planning = planning_losses(predictions, targets, self.model.speed_class_weights, self.config)
        perception = perception_losses(predictions, targets, self.config.perception)
        if self.stage == "perception":
            loss = perception["perception"]
        elif self.stage == "planning":
            loss = planning["planning"]
        else:
            loss = planning["planning"] + perception["perception"]
        return {"loss": loss, **{k: v.detach() for k, v in {**planning, **perception}.items()}}
