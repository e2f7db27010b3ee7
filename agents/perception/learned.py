"""`LearnedAgent`: what transfuser, diffusiondrive and diffe2e share around their models.

The sensors (front camera and LiDAR at the current frame), the feature and target builders (so that the
three agents share one feature cache), the checkpoint shipped beside the agent's module, and the training
hooks the loop calls. The optimiser is `Agent.optimizers`' default, the shared protocol of
`navsim_lite.training.protocol` (agents.md §8.6), which a learned agent does not override.
"""

from __future__ import annotations

import sys
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
import torch
from torch import nn

from navsim_lite.agent import Agent, FeatureBuilder, SensorConfig, TargetBuilder
from navsim_lite.agents.perception.config import LearnedAgentConfig
from navsim_lite.agents.perception.features import shared_feature_builders
from navsim_lite.agents.perception.targets import shared_target_builders
from navsim_lite.errors import InputError
from navsim_lite.registry import config_to_dict

SHIPPED_CHECKPOINT_FILE = "checkpoint.pt"


class LearnedAgent(Agent):
    """Base of the agents built on `Perception`. A subclass sets ``name`` and ``config_class`` (a
    `LearnedAgentConfig`), builds its model in `build_model` and defines `compute_loss`; it overrides
    `forward` when its model needs the targets or the per-sample generators (diffusion noise).

    Non-parameter state that must travel with the weights (anchors, normalisation ranges) belongs in
    registered buffers of the model, so that its ``state_dict`` carries it and ``weights_only`` loads it."""

    config_class = LearnedAgentConfig
    config: LearnedAgentConfig
    sensors = SensorConfig(cameras=("cam_f0",), lidar=True)

    def __init__(self, config: LearnedAgentConfig | None = None):
        super().__init__(config)
        self.model: nn.Module = self.build_model()

    def build_model(self) -> nn.Module:
        raise NotImplementedError(f"agent {self.name!r} must build its model")

    # --- evaluation -----------------------------------------------------------------------------------
    @classmethod
    def shipped_checkpoint(cls) -> Path:
        """``checkpoint.pt`` beside the module that defines the agent class."""
        return Path(sys.modules[cls.__module__].__file__).with_name(SHIPPED_CHECKPOINT_FILE)

    def initialize(self, checkpoint: Path | None = None) -> None:
        """Load ``checkpoint``, else the shipped one. Without either, refuse: an untrained network's plans
        would be scored as if they were the agent's; ``use_shipped_checkpoint=false`` asks for exactly
        that (random initialisation), for sanity checks."""
        if checkpoint is None and self.config.use_shipped_checkpoint:
            checkpoint = self.shipped_checkpoint()
            if not checkpoint.is_file():
                raise InputError(
                    f"agent {self.name!r}: no trained weights ({checkpoint} is missing); train one with "
                    f"`navsim-lite train --agent {self.name}` and pass --checkpoint, or --set "
                    "use_shipped_checkpoint=false to evaluate the untrained network"
                )
        super().initialize(checkpoint)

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
