"""DiffE2E's planning losses (paper §3.3, App. A; agents.md §8.5) and the speed targets they use.

- reconstruction: ``trajectory_weight`` · L1 (or squared L2) between the decoder's read-out and its target
  (the clean normalised trajectory, or the noise for ε-prediction), averaged over the 8 × 3 values;
- speed class: class-weighted cross-entropy over brake / walking / low / high, normalised by the batch size
  as the paper's formula (not by the sum of the weights, as ``F.cross_entropy(weight=...)`` would);
- speed: L1 between the regressed and the mean GT speed over the horizon (m/s).

The speed targets come from the GT trajectory alone, so that the class weights can be fitted on the train
split's trajectories before training.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import TYPE_CHECKING

import torch
import torch.nn.functional as F

from navsim_lite.agent import INTERVAL_S

if TYPE_CHECKING:  # pragma: no cover
    from navsim_lite.agents.diffe2e.config import DiffE2EConfig

SPEED_CLASSES = ("brake", "walking", "low", "high")
NUM_SPEED_CLASSES = len(SPEED_CLASSES)
SPEED_CLASS_HORIZON_S = 2.0  # agents.md §8.5: the class is read at +2 s


def future_speeds(trajectory: torch.Tensor) -> torch.Tensor:
    """``(..., N, 3)`` poses at 0.5 s steps -> ``(..., N)`` speed over each step (from the origin first)."""
    positions = F.pad(trajectory[..., :2], (0, 0, 1, 0))
    return (positions[..., 1:, :] - positions[..., :-1, :]).norm(dim=-1) / INTERVAL_S


def speed_targets(trajectory: torch.Tensor, config: DiffE2EConfig) -> tuple[torch.Tensor, torch.Tensor]:
    """``(B,)`` class index and ``(B,)`` mean speed of GT trajectories ``(B, N, 3)``.

    The class reads the speed at +2 s, the central difference of the poses 0.5 s before and after it:
    brake below ``thresholds[0]`` ("decelerating to" a near stop; a car already standing is braking too),
    walking below ``thresholds[1]``, low below ``thresholds[2]``, high from there on."""
    index = round(SPEED_CLASS_HORIZON_S / INTERVAL_S) - 1  # pose k is at (k + 1) · interval
    if not 1 <= index < trajectory.shape[-2] - 1:
        raise ValueError(f"a {trajectory.shape[-2]}-pose trajectory has no central difference at +2 s")
    delta = trajectory[..., index + 1, :2] - trajectory[..., index - 1, :2]
    speed_at_horizon = delta.norm(dim=-1) / (2 * INTERVAL_S)
    thresholds = torch.tensor(config.speed_class_thresholds, dtype=speed_at_horizon.dtype)
    classes = torch.bucketize(speed_at_horizon, thresholds.to(speed_at_horizon.device), right=True)
    return classes, future_speeds(trajectory).mean(dim=-1)


def speed_class_weights(trajectories: torch.Tensor, config: DiffE2EConfig) -> torch.Tensor:
    """Inverse-frequency weights ``N / (C · n_c)`` of the speed classes of ``(N, 8, 3)`` train
    trajectories, with ``speed_class_smoothing`` added to every count (so an absent class gets a large but
    finite weight); float32 ``(4,)``."""
    classes, _ = speed_targets(trajectories, config)
    counts = torch.bincount(classes, minlength=NUM_SPEED_CLASSES).double() + config.speed_class_smoothing
    return (counts.sum() / (NUM_SPEED_CLASSES * counts)).float()


def planning_losses(
    predictions: Mapping[str, torch.Tensor],
    targets: Mapping[str, torch.Tensor],
    class_weights: torch.Tensor,
    config: DiffE2EConfig,
) -> dict[str, torch.Tensor]:
    """``trajectory`` and, with explicit heads, ``speed_class`` and ``speed``, each already multiplied by
    its weight, and ``planning``, their sum."""
    error = predictions["denoiser_output"] - predictions["denoiser_target"]
    reconstruction = error.abs().mean() if config.reconstruction_norm == "l1" else error.square().mean()
    losses = {"trajectory": config.trajectory_weight * reconstruction}
    if "speed_logits" in predictions:
        classes, mean_speed = speed_targets(targets["trajectory"], config)
        cross_entropy = F.cross_entropy(predictions["speed_logits"], classes, reduction="none")
        losses["speed_class"] = config.speed_class_weight * (class_weights[classes] * cross_entropy).mean()
        losses["speed"] = config.speed_regression_weight * F.l1_loss(predictions["speed"], mean_speed)
    losses["planning"] = sum(losses.values())
    return losses
