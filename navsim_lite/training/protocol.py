"""The training protocol every learned agent shares (agents.md §8.6), in one place.

AdamW (lr 1e-3, weight decay 1e-4), a linear warm-up over the first epoch and a cosine decay to 1e-5 for
the rest, both stepped once per optimiser step; batch 32, fp32, gradients clipped to norm 1.0. Agents get
it through `Agent.optimizers(schedule)`, whose default is `build_optimizer`; the loop applies the batch size
and the clipping.

The learning rate of optimiser step ``s`` (0-based) of ``T = epochs * steps_per_epoch``, with
``W = steps_per_epoch`` warm-up steps, is ``lr * (s + 1) / W`` for ``s < W`` and, after that,
``final + (lr - final) * (1 + cos(pi * (s - W + 1) / (T - W))) / 2``: the last warm-up step runs at ``lr``
and the last step of the run at ``final``. A one-epoch run only warms up.
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:  # pragma: no cover
    import torch


@dataclass(frozen=True)
class ProtocolConfig:
    learning_rate: float = 1e-3
    final_learning_rate: float = 1e-5
    weight_decay: float = 1e-4
    warmup_epochs: int = 1
    batch_size: int = 32
    gradient_clip_norm: float = 1.0


PROTOCOL = ProtocolConfig()


@dataclass(frozen=True)
class TrainingSchedule:
    """How many optimiser steps a run takes: what a learning-rate schedule needs to know."""

    epochs: int
    steps_per_epoch: int

    def __post_init__(self):
        if self.epochs < 1 or self.steps_per_epoch < 1:
            raise ValueError(f"TrainingSchedule needs >= 1 epoch and step per epoch, got {self}")

    @property
    def total_steps(self) -> int:
        return self.epochs * self.steps_per_epoch


def learning_rate_at(step: int, schedule: TrainingSchedule, config: ProtocolConfig = PROTOCOL) -> float:
    """The learning rate of optimiser step ``step`` (0-based); see the module docstring."""
    warmup = min(config.warmup_epochs * schedule.steps_per_epoch, schedule.total_steps)
    if step < warmup or warmup == schedule.total_steps:
        return config.learning_rate * min(step + 1, warmup) / warmup
    progress = min(1.0, (step - warmup + 1) / (schedule.total_steps - warmup))
    cosine = 0.5 * (1.0 + math.cos(math.pi * progress))
    return config.final_learning_rate + (config.learning_rate - config.final_learning_rate) * cosine


def build_optimizer(
    parameters: Iterable[torch.nn.Parameter] | Iterable[dict[str, Any]],
    schedule: TrainingSchedule,
    config: ProtocolConfig = PROTOCOL,
) -> tuple[torch.optim.AdamW, torch.optim.lr_scheduler.LambdaLR]:
    """AdamW and its per-step warm-up + cosine scheduler (call ``scheduler.step()`` after every
    ``optimizer.step()``). Both ``state_dict()``s hold only tensors and plain values, so a checkpoint that
    carries them loads with ``torch.load(weights_only=True)``.

    Parameters whose gradient is None at a step (frozen with ``requires_grad=False``, or unused by the
    loss, with gradients zeroed to None) are skipped by AdamW, weight decay included."""
    import torch

    optimizer = torch.optim.AdamW(parameters, lr=config.learning_rate, weight_decay=config.weight_decay)

    def factor(step: int) -> float:  # a plain function: LambdaLR leaves it out of its state_dict
        return learning_rate_at(step, schedule, config) / config.learning_rate

    return optimizer, torch.optim.lr_scheduler.LambdaLR(optimizer, factor)
