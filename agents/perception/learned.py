"""`LearnedAgent`: what transfuser, diffusiondrive and diffe2e share around their models.

The sensors (front camera and LiDAR at the current frame), the feature and target builders (so that the
three agents share one feature cache), the shipped weights (`ShippedModelAgent`: ``checkpoint.pt`` and its
ONNX export beside the agent's module) and the training hooks the loop calls. The optimiser is
`Agent.optimizers`' default, the shared protocol of `navsim_lite.training.protocol` (agents.md §8.6),
which a learned agent does not override.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import TYPE_CHECKING, Any

import numpy as np

from navsim_lite.agent import FeatureBuilder, SensorConfig, TargetBuilder
from navsim_lite.agents.perception.config import LearnedAgentConfig
from navsim_lite.agents.perception.features import shared_feature_builders
from navsim_lite.agents.perception.targets import shared_target_builders
from navsim_lite.inference.shipped import ShippedModelAgent
from navsim_lite.registry import config_to_dict

if TYPE_CHECKING:  # pragma: no cover
    import torch


class LearnedAgent(ShippedModelAgent):
    """Base of the agents built on `Perception`. A subclass sets ``name`` and ``config_class`` (a
    `LearnedAgentConfig`), builds its model in `build_model` and defines `compute_loss`; it overrides
    `forward` when its model needs the targets or the per-sample generators (diffusion noise). Its model
    has ``plan(features, noise)`` and ``start_noise_draws`` (`ShippedModelAgent.plan`), the graph the
    ONNX export runs.

    Non-parameter state that must travel with the weights (anchors, normalisation ranges) belongs in
    registered buffers of the model, so that its ``state_dict`` carries it and ``weights_only`` loads it."""

    config_class = LearnedAgentConfig
    config: LearnedAgentConfig
    sensors = SensorConfig(cameras=("cam_f0",), lidar=True)

    def forward(
        self,
        features: Mapping[str, torch.Tensor],
        targets: Mapping[str, torch.Tensor] | None = None,
        generators: Sequence[torch.Generator] | None = None,
    ) -> dict[str, torch.Tensor]:
        """The model's own forward: every learned model takes ``(features, targets, generators)``, since
        diffusion heads draw their noise from the per-sample generators and train on another path when
        ``targets`` are given."""
        return self.model(features, targets, generators)

    # --- training hooks -------------------------------------------------------------------------------
    def feature_builders(self) -> list[FeatureBuilder]:
        return shared_feature_builders()

    def target_builders(self) -> list[TargetBuilder]:
        return shared_target_builders()

    def on_epoch_start(self, epoch: int, num_epochs: int) -> None:
        """Called by the training loop before each epoch (0-based); DiffE2E switches stages here."""

    def fit_data_statistics(self, trajectories: np.ndarray) -> None:
        """Called with the train split's trajectory targets ``(N, 8, 3)`` before the first epoch of a fresh
        run (anchors, normalisation ranges). Models that derive state from them define a method of the
        same name and keep what they derive in buffers."""
        fit = getattr(self.model, "fit_data_statistics", None)
        if fit is not None:
            fit(trajectories)

    def checkpoint_payload(self) -> dict[str, Any]:
        return {**super().checkpoint_payload(), "config": config_to_dict(self.config)}
