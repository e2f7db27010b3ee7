"""Sizes and loss weights of the shared perception trunk ("TinyFuser", agents.md §8.2).

Each field's comment gives NAVSIM TransFuser's value; where ours differs it is the small-scale choice
(2 CPU cores, 64×256 camera, 64×64 LiDAR), scaled so that the token counts that matter stay NAVSIM's:
64 BEV tokens, 1 ego + 30 agent queries.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal

from navsim_lite.inference.shipped import ShippedModelConfig

# diffusers' timestep spacings (`navsim_lite.agents.perception.diffusion.DiffusionSchedule.inference_timesteps`)
TimestepSpacing = Literal["trailing", "leading"]


@dataclass
class PerceptionConfig:
    lidar_size: tuple[int, int] = (64, 64)  # ours (NAVSIM 256×256): the lidar_bev feature, 1 px/m over ±32 m

    # --- encoders (NAVSIM: two timm ResNet-34, 3-4-6-3 BasicBlocks, widths 64/128/256/512) ---------------
    channels: tuple[int, ...] = (16, 24, 32, 64)  # ours; one width per stage, shared by both branches
    image_strides: tuple[int, ...] = (2, 2, 2, 2)  # after a stride-2 stem: total 32 as ResNet-34 => 2×8
    lidar_strides: tuple[int, ...] = (1, 2, 2, 1)  # ours: total 8 on 64×64 => 8×8, NAVSIM's 64 BEV tokens
    norm_groups: int = 8  # GroupNorm groups (gcd with the width); NAVSIM uses BatchNorm, see trunk.py

    # --- fusion transformer after each stage (NAVSIM: anchors 8×32 and 8×8, 2 blocks, MLP ×4) ---------
    image_anchor: tuple[int, int] = (2, 8)  # ours
    lidar_anchor: tuple[int, int] = (4, 4)  # ours
    fusion_blocks: int = 1  # ours (agents.md §8.8 allows 1)
    fusion_heads: int = 4  # NAVSIM
    fusion_mlp_ratio: int = 2  # ours
    fusion_dropout: float = 0.0  # NAVSIM 0.1; ours 0 so that training depends only on (seed, data order)

    # --- top-down BEV path and semantic head (NAVSIM: 64 channels @ 64×64, 7 classes @ 128×256) --------
    topdown_channels: int = 16  # ours
    topdown_size: tuple[int, int] = (32, 32)  # ours: 2 m/px over ±32 m
    bev_classes: int = 7  # NAVSIM
    bev_semantic_size: tuple[int, int] = (32, 64)  # ours: 1 m/px over the forward half

    # --- perception decoder (NAVSIM: d 256, 8 heads, FFN 1024, 3 layers, dropout 0, 30 agents) -------
    d_model: int = 128  # ours
    decoder_heads: int = 4  # ours
    decoder_ffn: int = 256  # ours; also the hidden width of the agent box MLP (NAVSIM 1024)
    decoder_layers: int = 3  # NAVSIM
    num_agents: int = 30  # NAVSIM
    status_dim: int = 8  # NAVSIM: command one-hot (4), velocity (2), acceleration (2)
    agent_xy_range_m: float = 32.0  # NAVSIM: box centres are tanh·32 (the LiDAR square)
    # DiffE2E's condition reads the final 2×8 image grid projected to d_model. Off by default so that an
    # agent that does not read it has no parameter without a gradient (DistributedDataParallel rejects
    # those unless it is told to search for them every step).
    image_tokens: bool = False

    # --- auxiliary loss weights (NAVSIM; the same for every agent, agents.md §8.2) ---------------------
    agent_class_weight: float = 10.0  # also the weight of the BCE term in the Hungarian matching cost
    agent_box_weight: float = 1.0  # also the weight of the (x, y) L1 term in the matching cost
    bev_semantic_weight: float = 10.0


@dataclass
class LearnedAgentConfig(ShippedModelConfig):
    """What every learned agent's configuration has: the shared trunk, and (`ShippedModelConfig`) whether
    to load the weights shipped beside the agent and on which runtime. The batch size is the training
    protocol's (`navsim_lite.training.protocol`, ``--batch-size``), the same for every agent, so it is not
    an agent setting."""

    perception: PerceptionConfig = field(default_factory=PerceptionConfig)
