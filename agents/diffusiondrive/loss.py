"""DiffusionDrive's trajectory loss (hustvl/DiffusionDrive ``modules/multimodal_loss.py``, agents.md §4.7).

Per cascade layer: the positive mode is the one whose *anchor* is closest to the human trajectory (mean
Euclidean (x, y) distance over the waypoints: assigned by anchor, not by prediction); a sigmoid focal loss
trains every mode's score against that one-hot label and an L1 loss pulls the positive mode's 8 × 3
prediction onto the human trajectory. Total = trajectory_weight · Σ_layers(score_weight · focal +
regression_weight · L1) = 12 · Σ(10 · focal + 8 · L1).
"""

from __future__ import annotations

from collections.abc import Mapping

import torch
from torch.nn import functional as F

from navsim_lite.agents.diffusiondrive.config import DiffusionDriveConfig
from navsim_lite.agents.perception.loss import perception_losses


def positive_modes(trajectory: torch.Tensor, anchors: torch.Tensor) -> torch.Tensor:
    """Index ``(B,)`` of the anchor ``(K, P, 2)`` nearest to each ``trajectory (B, P, >=2)``."""
    distances = torch.linalg.vector_norm(trajectory[:, None, :, :2] - anchors[None], dim=-1).mean(dim=-1)
    return distances.argmin(dim=-1)


def sigmoid_focal_loss(
    logits: torch.Tensor, labels: torch.Tensor, gamma: float, alpha: float
) -> torch.Tensor:
    """mmdet's ``py_sigmoid_focal_loss`` with mean reduction: BCE · (α or 1 − α) · (1 − p_t)^γ."""
    probability = logits.sigmoid()
    miss = (1 - probability) * labels + probability * (1 - labels)  # 1 − p_t
    weight = (alpha * labels + (1 - alpha) * (1 - labels)) * miss.pow(gamma)
    return (F.binary_cross_entropy_with_logits(logits, labels, reduction="none") * weight).mean()


def trajectory_losses(
    cascade_trajectories: torch.Tensor,
    cascade_score_logits: torch.Tensor,
    trajectory: torch.Tensor,
    anchors: torch.Tensor,
    config: DiffusionDriveConfig,
) -> dict[str, torch.Tensor]:
    """``trajectory`` (the weighted total) and each layer's unweighted ``score_layer{i}`` and
    ``regression_layer{i}``. Inputs: ``(B, L, K, P, 3)``, ``(B, L, K)``, the human
    ``trajectory (B, P, 3)`` and the ``anchors (K, P, 2)``."""
    positive = positive_modes(trajectory, anchors)
    batch = torch.arange(len(positive), device=positive.device)
    labels = F.one_hot(positive, cascade_score_logits.shape[-1]).to(cascade_score_logits.dtype)
    total = cascade_score_logits.new_zeros(())
    terms: dict[str, torch.Tensor] = {}
    for layer in range(cascade_trajectories.shape[1]):
        score = sigmoid_focal_loss(
            cascade_score_logits[:, layer], labels, config.focal_gamma, config.focal_alpha
        )
        regression = F.l1_loss(cascade_trajectories[batch, layer, positive], trajectory)
        total = total + config.score_weight * score + config.regression_weight * regression
        terms[f"score_layer{layer}"] = score
        terms[f"regression_layer{layer}"] = regression
    return {"trajectory": config.trajectory_weight * total, **terms}


def diffusiondrive_loss(
    targets: Mapping[str, torch.Tensor],
    predictions: Mapping[str, torch.Tensor],
    anchors: torch.Tensor,
    config: DiffusionDriveConfig,
) -> dict[str, torch.Tensor]:
    """``loss`` (what is minimised) and every term, detached: ``trajectory`` (weighted), the per-layer
    ``score_layer{i}`` and ``regression_layer{i}`` (unweighted), and the shared perception terms
    ``agent_class``, ``agent_box``, ``bev_semantic`` and ``perception`` (weighted 10 / 1 / 10 for every agent;
    DiffusionDrive itself weights its BEV term 14, agents.md §4.7, §8.2)."""
    trajectory = trajectory_losses(
        predictions["cascade_trajectories"],
        predictions["cascade_score_logits"],
        targets["trajectory"],
        anchors,
        config,
    )
    perception = perception_losses(predictions, targets, config.perception)
    terms = {**trajectory, **perception}
    return {
        "loss": trajectory["trajectory"] + perception["perception"],
        **{k: v.detach() for k, v in terms.items()},
    }
