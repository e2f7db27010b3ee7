from __future__ import annotations

from dataclasses import dataclass

from navsim_lite.inference.shipped import ShippedModelConfig


@dataclass
class EgoStatusMLPConfig(ShippedModelConfig):
    """NAVSIM's ``EgoStatusMLPAgent`` (hidden 512, Adam 1e-4, 50 epochs) shrunk so that its shipped
    checkpoint stays under 1 MB: hidden 256; a larger learning rate because our train split is small."""

    hidden_dim: int = 256
    learning_rate: float = 1e-3
    num_poses: int = 8
    interval_s: float = 0.5
