"""The perception decoder of NAVSIM TransFuser (agents.md §3.3, §8.2) and `Perception`, the trunk every
learned agent shares.

Keys are the 64 BEV tokens of the fused 8×8 LiDAR-branch map and one status token, plus learned positions;
queries are 1 ego query and 30 agent queries; 3 post-norm transformer decoder layers (PyTorch's
default, as TransFuser; `attention.py`'s lean equivalent). The agent head turns each agent query into a box and an existence logit; the ego
query is left to the planning head of each agent.
"""

from __future__ import annotations

import math
from collections.abc import Mapping

import torch
from torch import nn

from navsim_lite.agents.perception.attention import DecoderLayer, TransformerDecoder
from navsim_lite.agents.perception.config import PerceptionConfig
from navsim_lite.agents.perception.trunk import TinyFuser

BOX_PARAMETERS = 5  # x, y, heading, length, width

PerceptionOutput = dict[str, torch.Tensor]
"""``bev_tokens (B, 64, d)``, ``bev_map (B, d, 8, 8)``, ``bev_topdown (B, 16, 32, 32)``,
``status_token (B, 1, d)``, ``ego_query (B, d)``, ``agent_queries (B, 30, d)``, ``agent_boxes (B, 30, 5)``,
``agent_logits (B, 30)``, ``bev_semantic_logits (B, 7, 32, 64)``, and ``image_tokens (B, 16, d)`` when
``config.image_tokens``."""


class AgentHead(nn.Module):
    """Box MLP and existence logit of TransFuser's agent head: x, y = tanh·32 m, heading = tanh·π,
    length and width unconstrained."""

    def __init__(self, config: PerceptionConfig):
        super().__init__()
        self.xy_range_m = config.agent_xy_range_m
        self.box = nn.Sequential(
            nn.Linear(config.d_model, config.decoder_ffn),
            nn.ReLU(),
            nn.Linear(config.decoder_ffn, BOX_PARAMETERS),
        )
        self.existence = nn.Linear(config.d_model, 1)

    def forward(self, agent_queries: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        raw = self.box(agent_queries)
        boxes = torch.cat(
            [raw[..., :2].tanh() * self.xy_range_m, raw[..., 2:3].tanh() * math.pi, raw[..., 3:]], dim=-1
        )
        return boxes, self.existence(agent_queries).squeeze(-1)


class Perception(nn.Module):
    """``features`` (``camera``, ``lidar_bev``, ``status``; batched) -> `PerceptionOutput`."""

    def __init__(self, config: PerceptionConfig):
        super().__init__()
        self.config = config
        d_model, final_width = config.d_model, config.channels[-1]
        self.trunk = TinyFuser(config)
        self.bev_projection = nn.Conv2d(final_width, d_model, 1)
        self.status_projection = nn.Linear(config.status_dim, d_model)
        bev_cells = _final_lidar_cells(config)
        # learned positions of the keys (64 BEV cells, then the status token) and the queries (ego, agents);
        # TransFuser's nn.Embedding tables, initialised N(0, 1) as nn.Embedding is
        self.bev_position = nn.Parameter(torch.randn(1, bev_cells, d_model))
        self.status_position = nn.Parameter(torch.randn(1, 1, d_model))
        self.queries = nn.Parameter(torch.randn(1, 1 + config.num_agents, d_model))
        self.decoder = TransformerDecoder(
            lambda: DecoderLayer(d_model, config.decoder_heads, config.decoder_ffn, norm_first=False),
            config.decoder_layers,
        )
        self.agent_head = AgentHead(config)
        self.image_projection = nn.Linear(final_width, d_model) if config.image_tokens else None

    def forward(self, features: Mapping[str, torch.Tensor]) -> PerceptionOutput:
        maps = self.trunk(features["camera"], features["lidar_bev"])
        bev_map = self.bev_projection(maps["lidar_map"])
        bev_tokens = bev_map.flatten(2).transpose(1, 2) + self.bev_position
        status_token = self.status_projection(features["status"]).unsqueeze(1)
        keys = torch.cat([bev_tokens, status_token + self.status_position], dim=1)
        queries = self.decoder(self.queries.expand(len(keys), -1, -1), keys)
        agent_queries = queries[:, 1:]
        agent_boxes, agent_logits = self.agent_head(agent_queries)
        output = {
            "bev_tokens": bev_tokens,
            "bev_map": bev_map,
            "bev_topdown": maps["bev_topdown"],
            "status_token": status_token,
            "ego_query": queries[:, 0],
            "agent_queries": agent_queries,
            "agent_boxes": agent_boxes,
            "agent_logits": agent_logits,
            "bev_semantic_logits": maps["bev_semantic_logits"],
        }
        if self.image_projection is not None:
            output["image_tokens"] = self.image_projection(maps["image_map"].flatten(2).transpose(1, 2))
        return output


def _final_lidar_cells(config: PerceptionConfig) -> int:
    """64 for the 64×64 LiDAR grid: the stem halves each side, the stage strides divide it further."""
    stride = 2 * math.prod(config.lidar_strides)
    return math.prod(side // stride for side in config.lidar_size)
