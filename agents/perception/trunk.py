"""TinyFuser: NAVSIM TransFuser's backbone (agents.md §3.2) at the small scale of §8.2.

An image and a LiDAR encoder run their stages in lock-step; after each stage a fusion transformer attends
over both maps average-pooled to fixed anchors and writes its output back into both branches, bilinearly
upsampled and added. The final LiDAR-branch map (8×8, the decoder's 64 BEV tokens) also feeds a top-down
path to a 32×32 map (2 m/px over ±32 m) and the BEV semantic head.

Normalisation is GroupNorm, not TransFuser's BatchNorm: every sample is normalised by itself, so a sample's
output does not depend on the rest of its batch, and batch-1 inference, DDP shards and one-process training
compute the same function (BatchNorm would need statistics synchronised across shards and switches to
running statistics at inference). Weights are randomly initialised: nothing is downloaded.
"""

from __future__ import annotations

import math

import torch
import torch.nn.functional as F
from torch import nn

from navsim_lite.agents.perception.attention import MultiHeadAttention
from navsim_lite.agents.perception.config import PerceptionConfig

CAMERA_SCALE = 1.0 / 255.0  # the camera feature is uint8-valued; TransFuser feeds [0, 1] (no mean/std)


def group_norm(channels: int, groups: int) -> nn.GroupNorm:
    return nn.GroupNorm(math.gcd(groups, channels), channels)


class BasicBlock(nn.Module):
    """ResNet's BasicBlock (two 3×3 convolutions and a shortcut) with GroupNorm."""

    def __init__(self, in_channels: int, out_channels: int, stride: int, groups: int):
        super().__init__()
        self.conv1 = nn.Conv2d(in_channels, out_channels, 3, stride, padding=1, bias=False)
        self.norm1 = group_norm(out_channels, groups)
        self.conv2 = nn.Conv2d(out_channels, out_channels, 3, padding=1, bias=False)
        self.norm2 = group_norm(out_channels, groups)
        self.shortcut: nn.Module = nn.Identity()
        if stride != 1 or in_channels != out_channels:
            self.shortcut = nn.Sequential(
                nn.Conv2d(in_channels, out_channels, 1, stride, bias=False), group_norm(out_channels, groups)
            )

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        y = F.relu(self.norm1(self.conv1(x)))
        return F.relu(self.norm2(self.conv2(y)) + self.shortcut(x))


class Encoder(nn.Module):
    """A stride-2 stem and one BasicBlock per stage; the stages are run one at a time by `TinyFuser`."""

    def __init__(self, in_channels: int, channels: tuple[int, ...], strides: tuple[int, ...], groups: int):
        super().__init__()
        self.stem = nn.Sequential(
            nn.Conv2d(in_channels, channels[0], 3, stride=2, padding=1, bias=False),
            group_norm(channels[0], groups),
            nn.ReLU(),
        )
        widths = (channels[0], *channels)
        self.stages = nn.ModuleList(
            BasicBlock(widths[i], widths[i + 1], strides[i], groups) for i in range(len(channels))
        )


class PreNormBlock(nn.Module):
    """GPT block of TransFuser's fusion transformer: pre-LayerNorm self-attention and ReLU MLP."""

    def __init__(self, width: int, heads: int, mlp_ratio: int, dropout: float):
        super().__init__()
        self.attention_norm = nn.LayerNorm(width)
        self.attention = MultiHeadAttention(width, heads, dropout)
        self.attention_dropout = nn.Dropout(dropout)
        self.mlp_norm = nn.LayerNorm(width)
        self.mlp = nn.Sequential(
            nn.Linear(width, mlp_ratio * width),
            nn.ReLU(),
            nn.Linear(mlp_ratio * width, width),
            nn.Dropout(dropout),
        )

    def forward(self, tokens: torch.Tensor) -> torch.Tensor:
        normed = self.attention_norm(tokens)
        tokens = tokens + self.attention_dropout(self.attention(normed))
        return tokens + self.mlp(self.mlp_norm(tokens))


class FusionTransformer(nn.Module):
    """One stage's fusion: pool both maps to their anchors, attend over the joined tokens (learned
    positions, zero-initialised as in TransFuser), and add the result back, upsampled, to each map.

    TransFuser's 1×1 convolutions between the LiDAR and image widths are not needed: both branches have the
    same width at every stage here."""

    def __init__(self, width: int, config: PerceptionConfig):
        super().__init__()
        self.image_anchor, self.lidar_anchor = tuple(config.image_anchor), tuple(config.lidar_anchor)
        self.num_image_tokens = math.prod(self.image_anchor)
        num_tokens = self.num_image_tokens + math.prod(self.lidar_anchor)
        self.position = nn.Parameter(torch.zeros(1, num_tokens, width))
        self.dropout = nn.Dropout(config.fusion_dropout)
        self.blocks = nn.Sequential(
            *(
                PreNormBlock(width, config.fusion_heads, config.fusion_mlp_ratio, config.fusion_dropout)
                for _ in range(config.fusion_blocks)
            )
        )
        self.norm = nn.LayerNorm(width)
        self.apply(_init_transformer_weights)

    def forward(self, image: torch.Tensor, lidar: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        image_grid = F.adaptive_avg_pool2d(image, self.image_anchor).flatten(2)
        lidar_grid = F.adaptive_avg_pool2d(lidar, self.lidar_anchor).flatten(2)
        tokens = torch.cat([image_grid, lidar_grid], dim=2).transpose(1, 2)
        tokens = self.norm(self.blocks(self.dropout(tokens + self.position)))
        image_tokens, lidar_tokens = tokens.transpose(1, 2).split(
            [self.num_image_tokens, tokens.shape[1] - self.num_image_tokens], dim=2
        )
        image = image + _resize(image_tokens.unflatten(2, self.image_anchor), image.shape[-2:])
        lidar = lidar + _resize(lidar_tokens.unflatten(2, self.lidar_anchor), lidar.shape[-2:])
        return image, lidar


def _init_transformer_weights(module: nn.Module) -> None:
    """TransFuser's GPT initialisation: linear weights N(0, 0.02), biases 0, LayerNorm 1 / 0."""
    if isinstance(module, nn.Linear):
        nn.init.normal_(module.weight, std=0.02)
        if module.bias is not None:
            nn.init.zeros_(module.bias)
    elif isinstance(module, nn.MultiheadAttention):  # its joint q/k/v projection is not an nn.Linear
        nn.init.normal_(module.in_proj_weight, std=0.02)
        nn.init.zeros_(module.in_proj_bias)
    elif isinstance(module, nn.LayerNorm):
        nn.init.ones_(module.weight)
        nn.init.zeros_(module.bias)


def _resize(x: torch.Tensor, size) -> torch.Tensor:
    return F.interpolate(x, size=tuple(size), mode="bilinear", align_corners=False)


class TopDownPath(nn.Module):
    """TransFuser's top-down path: 1×1 conv to the BEV width, ×2, 3×3 conv, resize to the BEV size, 3×3
    conv, each followed by a ReLU (no normalisation, as in TransFuser)."""

    def __init__(self, in_channels: int, config: PerceptionConfig):
        super().__init__()
        width = config.topdown_channels
        self.size = tuple(config.topdown_size)
        self.reduce = nn.Conv2d(in_channels, width, 1)
        self.conv_coarse = nn.Conv2d(width, width, 3, padding=1)
        self.conv_fine = nn.Conv2d(width, width, 3, padding=1)

    def forward(self, bev_map: torch.Tensor) -> torch.Tensor:
        x = F.relu(self.reduce(bev_map))
        x = F.relu(self.conv_coarse(_resize(x, (2 * x.shape[-2], 2 * x.shape[-1]))))
        return F.relu(self.conv_fine(_resize(x, self.size)))


class BevSemanticHead(nn.Module):
    """Per-pixel class logits of the forward half of the BEV square.

    TransFuser resizes the whole ±32 m map onto its forward-half target and leaves the network to learn
    the 32 m shift (agents.md §3.7); with receptive fields this small we drop that quirk: the rows of the
    forward half (x >= 0) are cropped first, so each target pixel reads the features of its own place."""

    def __init__(self, config: PerceptionConfig):
        super().__init__()
        width = config.topdown_channels
        self.size = tuple(config.bev_semantic_size)
        self.layers = nn.Sequential(
            nn.Conv2d(width, width, 3, padding=1), nn.ReLU(), nn.Conv2d(width, config.bev_classes, 1)
        )

    def forward(self, topdown: torch.Tensor) -> torch.Tensor:
        forward_half = topdown[:, :, topdown.shape[-2] // 2 :]  # rows are x ascending over [-32, 32) m
        return _resize(self.layers(forward_half), self.size)


class TinyFuser(nn.Module):
    """``(camera (B, 3, H, W) in 0..255, lidar_bev (B, 1, h, w))`` -> the fused maps, the top-down BEV
    map and the BEV semantic logits."""

    def __init__(self, config: PerceptionConfig):
        super().__init__()
        channels = tuple(config.channels)
        self.image_encoder = Encoder(3, channels, tuple(config.image_strides), config.norm_groups)
        self.lidar_encoder = Encoder(1, channels, tuple(config.lidar_strides), config.norm_groups)
        self.fusions = nn.ModuleList(FusionTransformer(width, config) for width in channels)
        self.topdown = TopDownPath(channels[-1], config)
        self.bev_semantic_head = BevSemanticHead(config)

    def forward(self, camera: torch.Tensor, lidar_bev: torch.Tensor) -> dict[str, torch.Tensor]:
        image = self.image_encoder.stem(camera * CAMERA_SCALE)
        lidar = self.lidar_encoder.stem(lidar_bev)
        stages = zip(self.image_encoder.stages, self.lidar_encoder.stages, self.fusions, strict=True)
        for image_stage, lidar_stage, fusion in stages:
            image, lidar = fusion(image_stage(image), lidar_stage(lidar))
        topdown = self.topdown(lidar)
        return {
            "image_map": image,  # (B, C, 2, 8)
            "lidar_map": lidar,  # (B, C, 8, 8): TransFuser's fused representation
            "bev_topdown": topdown,  # (B, topdown_channels, 32, 32)
            "bev_semantic_logits": self.bev_semantic_head(topdown),  # (B, classes, 32, 64)
        }
