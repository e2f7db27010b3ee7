"""The auxiliary perception losses every learned agent shares (NAVSIM TransFuser, agents.md §3.4).

Detection is DETR-style: per sample, the agent queries are assigned one-to-one to the target rows (valid
boxes and zero padding alike, as in NAVSIM's ``transfuser_loss.py``) by `scipy.optimize.linear_sum_assignment`
on ``class_weight · BCE(logit, valid) + box_weight · valid · L1(x, y)``. The matched box L1, summed over the
5 box parameters and counted on valid rows only, is divided by the number of valid boxes in the batch (at
least 1); the existence BCE is averaged over every query of the batch (queries matched to padding learn 0).
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np
import torch
import torch.nn.functional as F
from scipy.optimize import linear_sum_assignment

from navsim_lite.agents.perception.config import PerceptionConfig


def match_agents(
    boxes: torch.Tensor,
    logits: torch.Tensor,
    target_boxes: torch.Tensor,
    valid: torch.Tensor,
    config: PerceptionConfig,
) -> torch.Tensor:
    """``(B, Q)`` index of the target row assigned to each query: a permutation per sample, since there
    are as many target rows (padded) as queries."""
    if boxes.shape != target_boxes.shape:
        raise ValueError(f"{boxes.shape[1]} agent queries but {target_boxes.shape[1]} target rows")
    with torch.no_grad():
        labels = valid.float()[:, None, :]  # (B, 1, T)
        query_logits = logits[:, :, None]  # (B, Q, 1)
        # BCE with logits of every (query, target) pair: softplus(z) - y·z, computed stably
        class_cost = F.softplus(query_logits) - labels * query_logits
        xy_cost = (boxes[:, :, None, :2] - target_boxes[:, None, :, :2]).abs().sum(-1) * labels
        cost = config.agent_class_weight * class_cost + config.agent_box_weight * xy_cost
    cost = cost.cpu().double().numpy()
    assignment = np.empty(cost.shape[:2], dtype=np.int64)
    for sample, sample_cost in enumerate(cost):
        queries, rows = linear_sum_assignment(sample_cost)
        assignment[sample, queries] = rows
    return torch.from_numpy(assignment).to(boxes.device)


def perception_losses(
    predictions: Mapping[str, torch.Tensor], targets: Mapping[str, torch.Tensor], config: PerceptionConfig
) -> dict[str, torch.Tensor]:
    """``agent_class``, ``agent_box`` and ``bev_semantic``, each already multiplied by its weight, and
    ``perception``, their sum."""
    boxes, logits = predictions["agent_boxes"], predictions["agent_logits"]
    valid = targets["agent_valid"].bool()
    target_boxes = targets["agent_boxes"]
    assignment = match_agents(boxes, logits, target_boxes, valid, config)
    matched_boxes = torch.gather(target_boxes, 1, assignment[..., None].expand_as(target_boxes))
    matched_valid = torch.gather(valid, 1, assignment).float()

    box_l1 = (boxes - matched_boxes).abs().sum(-1) * matched_valid
    agent_box = box_l1.sum() / valid.sum().clamp(min=1)
    agent_class = F.binary_cross_entropy_with_logits(logits, matched_valid)
    bev_semantic = F.cross_entropy(predictions["bev_semantic_logits"], targets["bev_semantic"].long())

    losses = {
        "agent_class": config.agent_class_weight * agent_class,
        "agent_box": config.agent_box_weight * agent_box,
        "bev_semantic": config.bev_semantic_weight * bev_semantic,
    }
    losses["perception"] = losses["agent_class"] + losses["agent_box"] + losses["bev_semantic"]
    return losses
