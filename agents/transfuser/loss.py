"""TransFuser's loss: 10 · L1 on the 8 × (x, y, heading) trajectory plus the shared perception losses."""

from __future__ import annotations

from collections.abc import Mapping

import torch
import torch.nn.functional as F

from navsim_lite.agents.perception.loss import perception_losses
from navsim_lite.agents.transfuser.config import TransfuserConfig


def transfuser_loss(
    targets: Mapping[str, torch.Tensor], predictions: Mapping[str, torch.Tensor], config: TransfuserConfig
) -> dict[str, torch.Tensor]:
    """``loss`` (what is minimised) and every weighted term, detached: ``trajectory``, ``agent_class``,
    ``agent_box``, ``bev_semantic``, ``perception``."""
    trajectory = config.trajectory_weight * F.l1_loss(predictions["trajectory"], targets["trajectory"])
    perception = perception_losses(predictions, targets, config.perception)
    terms = {"trajectory": trajectory, **perception}
    return {"loss": trajectory + perception["perception"], **{k: v.detach() for k, v in terms.items()}}
