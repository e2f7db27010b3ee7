"""Lean attention and transformer-decoder layers with PyTorch's parameter layout.

`nn.MultiheadAttention` and `nn.TransformerDecoderLayer` spend most of their time at batch 1 on CPU in
Python-level argument checks and reshapes (about 0.3-0.5 ms per attention call here, more than the
arithmetic of a 10-token decoder), and `nn.MultiheadAttention` also averages attention weights nobody
reads unless told not to. These modules compute the same functions with one fused projection and
`F.scaled_dot_product_attention`, and keep PyTorch's parameter names (``in_proj_weight``,
``in_proj_bias``, ``out_proj``; ``self_attn``, ``multihead_attn``, ``linear1``, ``linear2``,
``norm1``-``norm3``; a stack's ``layers`` and ``norm``), so checkpoints written with the PyTorch modules
load unchanged and give the same outputs to float rounding.
"""

from __future__ import annotations

from collections.abc import Callable

import torch
from torch import nn
from torch.nn import functional as F


class MultiHeadAttention(nn.Module):
    """Batch-first multi-head attention ``(B, Lq, d), (B, Lk, d) -> (B, Lq, d)`` without the weights,
    initialised as `nn.MultiheadAttention` is (Xavier-uniform input projection, zero biases)."""

    def __init__(self, d_model: int, heads: int, dropout: float = 0.0):
        super().__init__()
        if d_model % heads:
            raise ValueError(f"d_model {d_model} is not divisible by {heads} heads")
        self.heads, self.dropout = heads, dropout
        self.in_proj_weight = nn.Parameter(torch.empty(3 * d_model, d_model))
        self.in_proj_bias = nn.Parameter(torch.zeros(3 * d_model))
        self.out_proj = nn.Linear(d_model, d_model)
        nn.init.xavier_uniform_(self.in_proj_weight)
        nn.init.zeros_(self.out_proj.bias)

    def forward(self, query: torch.Tensor, key_value: torch.Tensor | None = None) -> torch.Tensor:
        """Self-attention when ``key_value`` is None (one projection for q, k and v)."""
        if key_value is None:
            q, k, v = F.linear(query, self.in_proj_weight, self.in_proj_bias).chunk(3, dim=-1)
        else:
            d_model = query.shape[-1]
            q = F.linear(query, self.in_proj_weight[:d_model], self.in_proj_bias[:d_model])
            k, v = F.linear(key_value, self.in_proj_weight[d_model:], self.in_proj_bias[d_model:]).chunk(
                2, dim=-1
            )
        q, k, v = (self._split_heads(x) for x in (q, k, v))
        dropout = self.dropout if self.training else 0.0
        attended = F.scaled_dot_product_attention(q, k, v, dropout_p=dropout)
        return self.out_proj(attended.transpose(1, 2).flatten(2))

    def _split_heads(self, x: torch.Tensor) -> torch.Tensor:
        return x.unflatten(-1, (self.heads, -1)).transpose(1, 2)


class DecoderLayer(nn.Module):
    """`nn.TransformerDecoderLayer` (batch first, ReLU, no dropout): self-attention, cross-attention to
    ``memory``, FFN, each with a residual; LayerNorm after each (post-norm) or before (``norm_first``)."""

    def __init__(self, d_model: int, heads: int, ffn_dim: int, norm_first: bool):
        super().__init__()
        self.norm_first = norm_first
        self.self_attn = MultiHeadAttention(d_model, heads)
        self.multihead_attn = MultiHeadAttention(d_model, heads)
        self.linear1 = nn.Linear(d_model, ffn_dim)
        self.linear2 = nn.Linear(ffn_dim, d_model)
        self.norm1, self.norm2, self.norm3 = (nn.LayerNorm(d_model) for _ in range(3))

    def _ffn(self, x: torch.Tensor) -> torch.Tensor:
        return self.linear2(F.relu(self.linear1(x)))

    def forward(self, x: torch.Tensor, memory: torch.Tensor) -> torch.Tensor:
        if self.norm_first:
            x = x + self.self_attn(self.norm1(x))
            x = x + self.multihead_attn(self.norm2(x), memory)
            return x + self._ffn(self.norm3(x))
        x = self.norm1(x + self.self_attn(x))
        x = self.norm2(x + self.multihead_attn(x, memory))
        return self.norm3(x + self._ffn(x))


class TransformerDecoder(nn.Module):
    """`nn.TransformerDecoder`: ``num_layers`` independent layers from ``make_layer``, then ``norm``."""

    def __init__(self, make_layer: Callable[[], nn.Module], num_layers: int, norm: nn.Module | None = None):
        super().__init__()
        self.layers = nn.ModuleList(make_layer() for _ in range(num_layers))
        self.norm = norm

    def forward(self, x: torch.Tensor, memory: torch.Tensor) -> torch.Tensor:
        for layer in self.layers:
            x = layer(x, memory)
        return x if self.norm is None else self.norm(x)
