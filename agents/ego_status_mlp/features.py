"""Feature and target builders of the ego-status MLP (their names key the training cache); its trajectory
target is the one every learned agent shares."""

from __future__ import annotations

from typing import ClassVar

import numpy as np

from navsim_lite.agent import FeatureBuilder
from navsim_lite.agents.perception.targets import TrajectoryTarget
from navsim_lite.scene import AgentInput


class EgoStatusFeatures(FeatureBuilder):
    """``ego_status (8,)`` = velocity (2), acceleration (2), driving command one-hot (4) of the current
    frame, in NAVSIM's order (not TransFuser's, which puts the command first)."""

    name: ClassVar[str] = "ego_status_v1"

    def compute_features(self, agent_input: AgentInput) -> dict[str, np.ndarray]:
        status = agent_input.current
        vector = np.concatenate([status.velocity, status.acceleration, status.driving_command])
        return {"ego_status": vector.astype(np.float32)}


__all__ = ["EgoStatusFeatures", "TrajectoryTarget"]
