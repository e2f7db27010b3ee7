"""Validation after every epoch: PDMS through the real scorer, L2 and the loss, on a fixed set of val tokens.

By default that is the whole val split (the filtered synthetic val: 428 tokens). Measured on the shared
2-core machine under load (untrained agents, batch 32, one thread): after the first epoch a validation
costs 6 s for TransFuser, 14 s for DiffusionDrive and 6 s for DiffE2E (scoring alone 1.3 s), a few
per cent of a training epoch over 10,800 tokens. A 128-token subset costs 2 / 4 / 3 s, but per-token PDMS
spreads widely (standard deviation 0.39 for the shipped ego_status_mlp, PDMS 0.709 on val), so its mean
has a standard error of 0.034 against 0.019 for the whole split: too coarse to pick the best epoch. The
first epoch also reads the metric-cache entries (9 s for 428 tokens), which are then kept in memory.
``--val-tokens N`` takes the first N val tokens in the order of a hash of the token alone: the same for
every agent, seed and run, and a larger N only adds tokens.

Plans come from the agent's forward in eval mode with each token's evaluation seed, exactly as
``navsim-lite eval --seed 0`` would plan them from the same features. The val loss is the agent's loss
with the targets given (its training-style forward, in eval mode, the noise fixed per token).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

import numpy as np

from navsim_lite.agent import token_seed, torch_generator
from navsim_lite.training.dataset import SplitData

DEFAULT_VAL_TOKENS = 0  # the whole val split
EVAL_SEED = 0  # navsim-lite eval's default run seed: validation plans what eval would plan


def validation_tokens(tokens: Sequence[str], size: int) -> list[str]:
    """The fixed subset of ``size`` tokens (all of them for ``size`` 0 or beyond the split), sorted."""
    if size <= 0 or size >= len(tokens):
        return sorted(tokens)
    return sorted(sorted(tokens, key=lambda token: token_seed(EVAL_SEED, token))[:size])


class Validator:
    """Scores an agent on ``data`` (the val subset's cached features and targets); ``source`` supplies
    the scenes that the metric cache checks its entries against (and builds missing ones from)."""

    def __init__(self, data: SplitData, source, metric_cache, interval_s: float, batch_size: int):
        self.data = data
        self.interval_s = interval_s
        self.batch_size = batch_size
        self.entries = [metric_cache.get_scene(source.scene(token)) for token in data.tokens]
        self.seeds = [token_seed(EVAL_SEED, token) for token in data.tokens]

    def __call__(self, agent) -> dict[str, Any]:
        """``{"pdms", "l2_m", "loss": {term: mean}}`` over the subset, plus ``"perception"`` (BEV mIoU,
        detection recall at 2 m) for agents on the shared perception trunk."""
        import torch

        plans, loss_sums, perception = [], {}, None
        agent.model.eval()
        with torch.no_grad():
            for start in range(0, len(self.data), self.batch_size):
                indices = np.arange(start, min(start + self.batch_size, len(self.data)))
                features, targets = self.data.batch(indices)
                planned = agent.forward(features, generators=self._generators(indices))
                plans.append(planned["trajectory"].double().numpy())
                # the loss with the targets given, as in training (the noise is the token's, fixed)
                predictions = agent.forward(features, targets, self._generators(indices))
                for key, value in agent.compute_loss(features, targets, predictions).items():
                    loss_sums[key] = loss_sums.get(key, 0.0) + float(value) * len(indices)
                if "bev_semantic_logits" in predictions:  # agents on the shared perception trunk
                    perception = perception or perception_counts()
                    perception.add(_numpy(predictions), _numpy(targets))
        plans = np.concatenate(plans)
        truth = self.data.targets["trajectory"].astype(np.float64)
        l2 = float(np.linalg.norm(plans[..., :2] - truth[..., :2], axis=-1).mean())
        pdms = [
            float(entry.score(plan, self.interval_s).score[0])
            for entry, plan in zip(self.entries, plans, strict=True)
        ]
        return {
            "pdms": float(np.mean(pdms)),
            "l2_m": l2,
            "loss": {key: total / len(self.data) for key, total in loss_sums.items()},
            **({"perception": perception.result()} if perception is not None else {}),
        }

    def _generators(self, indices: np.ndarray) -> list:
        return [torch_generator(self.seeds[i]) for i in indices]


def perception_counts():
    """Counts for BEV mIoU and detection recall over the shared trunk's classes."""
    from navsim_lite.agents.perception.targets import BEV_CLASSES
    from navsim_lite.evaluation.perception_metrics import PerceptionCounts

    return PerceptionCounts(BEV_CLASSES)


def _numpy(tensors) -> dict[str, np.ndarray]:
    return {key: value.detach().numpy() for key, value in tensors.items()}
