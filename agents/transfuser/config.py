from __future__ import annotations

from dataclasses import dataclass

from navsim_lite.agents.perception.config import LearnedAgentConfig


@dataclass
class TransfuserConfig(LearnedAgentConfig):
    """NAVSIM TransFuser's planning head (Linear 256 -> 1024 -> 24, loss weight 10) at the trunk's small
    scale: d_model 128 -> 256 -> 8 × 3 (NAVSIM's 8 poses at 0.5 s, the shared trajectory target)."""

    trajectory_hidden: int = 256  # NAVSIM 1024
    trajectory_weight: float = 10.0  # NAVSIM
