"""Tiny DiffusionDrive (agents.md §4, §8.4): the shared perception trunk and a truncated-diffusion planning
head over 20 k-means anchors with a 2-layer scoring cascade.

The head, as DiffusionDrive's ``TrajectoryHead`` (hustvl/DiffusionDrive ``transfuser_model_v2.py``):

- every anchor (8 x, y waypoints) is normalised to [-1, 1] with the train split's min/max, noised (t < 50
  while training, t = 8 at inference), clipped and mapped back to metres;
- each noisy trajectory becomes one query: a sine embedding of its waypoints, then an MLP; the timestep
  gets a sinusoidal embedding and an MLP;
- each cascade layer samples the BEV feature map at the query's 8 waypoints (softmax-weighted), attends to
  the 30 agent queries and the ego query of the perception decoder, applies an FFN and a FiLM modulation by
  the timestep, and predicts a score and (x, y) offsets from its input waypoints plus a heading;
- layer 2 samples at, and offsets from, layer 1's *detached* waypoints but starts from the *same initial
  query features* as layer 1 (the original's choice, kept: features are not chained between layers);
- the top-scoring mode of the last layer is driven.

Choices where we differ from the original, all within agents.md §8.8: the BEV map is 32×32 at 2 m/px (not
64×64) and the per-layer value projection is a 1×1 convolution (not 3×3); d_model 128 and 16 sine
dimensions per coordinate; dropout 0 (original 0.1) so that training is a function of the seeds only.
Kept quirks: the FFN has no residual connection; the DDIM update goes from t to t − 1 whatever timestep is
evaluated next (schedule.py).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence

import numpy as np
import torch
from torch import nn
from torch.nn import functional as F

from navsim_lite.agents.diffusiondrive.config import DiffusionDriveConfig
from navsim_lite.agents.diffusiondrive.schedule import (
    denoising_step,
    diffusiondrive_schedule,
    inference_timesteps,
)
from navsim_lite.agents.perception.attention import MultiHeadAttention
from navsim_lite.agents.perception.decoder import Perception

BEV_HALF_EXTENT_M = 32.0  # bev_topdown and the 8×8 BEV tokens cover ±32 m around the ego (the LiDAR square)


# --- data statistics ------------------------------------------------------------------------------------
def kmeans(points: np.ndarray, k: int, restarts: int, iterations: int, seed: int) -> np.ndarray:
    """Centres ``(k, D)`` of Euclidean k-means on ``points (N, D)``: k-means++ seeding and Lloyd iterations,
    ``restarts`` times from one seeded generator; the lowest inertia wins. Deterministic for a given seed."""
    points = np.asarray(points, dtype=np.float64)
    if len(points) < k:
        raise ValueError(f"k-means needs at least k = {k} points, got {len(points)}")
    rng = np.random.default_rng(seed)
    best_centres, best_inertia = None, np.inf
    for _ in range(restarts):
        centres = _kmeans_plus_plus(points, k, rng)
        assignment = None
        for _ in range(iterations):
            distances = _squared_distances(points, centres)
            new_assignment = distances.argmin(axis=1)
            if assignment is not None and np.array_equal(new_assignment, assignment):
                break
            assignment = new_assignment
            for cluster in range(k):
                members = points[assignment == cluster]
                # An emptied cluster restarts at the point farthest from every centre.
                centres[cluster] = members.mean(axis=0) if len(members) else points[distances.min(1).argmax()]
        inertia = _squared_distances(points, centres).min(axis=1).sum()
        if inertia < best_inertia:
            best_centres, best_inertia = centres.copy(), inertia
    return best_centres


def _kmeans_plus_plus(points: np.ndarray, k: int, rng: np.random.Generator) -> np.ndarray:
    centres = [points[rng.integers(len(points))]]
    nearest = _squared_distances(points, centres[0][None]).ravel()
    for _ in range(1, k):
        total = nearest.sum()
        index = rng.choice(len(points), p=nearest / total) if total > 0 else rng.integers(len(points))
        centres.append(points[index])
        nearest = np.minimum(nearest, _squared_distances(points, points[index][None]).ravel())
    return np.array(centres)


def _squared_distances(points: np.ndarray, centres: np.ndarray) -> np.ndarray:
    return ((points[:, None, :] - centres[None, :, :]) ** 2).sum(axis=-1)


# --- embeddings -----------------------------------------------------------------------------------------
def waypoint_sine_embedding(points: torch.Tensor, dim_per_coordinate: int) -> torch.Tensor:
    """DAB-DETR's sine embedding of ``points (..., 2)`` in metres (scale 2π, temperature 10000): for y
    then x, ``dim_per_coordinate`` values (sin, cos) per frequency. Returns ``(..., 2 · dim)``."""
    exponents = torch.arange(dim_per_coordinate // 2, device=points.device, dtype=points.dtype)
    frequencies = 10000.0 ** (-2.0 * exponents / dim_per_coordinate)
    angles = 2 * math.pi * points[..., None] * frequencies  # (..., 2, dim / 2)
    embedding = torch.stack([angles.sin(), angles.cos()], dim=-1).flatten(-2)  # (..., 2, dim)
    return torch.cat([embedding[..., 1, :], embedding[..., 0, :]], dim=-1)


def timestep_embedding(timesteps: torch.Tensor, dim: int) -> torch.Tensor:
    """Sinusoidal embedding ``(B, dim)`` of integer timesteps ``(B,)`` (diffusion-policy's SinusoidalPosEmb)."""
    half = dim // 2
    frequencies = torch.exp(torch.arange(half, device=timesteps.device) * (-math.log(10000.0) / (half - 1)))
    angles = timesteps.float()[:, None] * frequencies[None]
    return torch.cat([angles.sin(), angles.cos()], dim=-1)


def _linear_relu_norm(in_dim: int, out_dim: int) -> list[nn.Module]:
    return [nn.Linear(in_dim, out_dim), nn.ReLU(), nn.LayerNorm(out_dim)]


# --- cascade decoder ------------------------------------------------------------------------------------
class WaypointBevAttention(nn.Module):
    """DiffusionDrive's ``GridSampleCrossBEVAttention``: bilinear samples of the BEV map at each mode's
    waypoints, weighted by a per-mode softmax over the waypoints, projected and added to the query. (The
    paper calls it deformable attention; the code samples exactly at the waypoints, no learned offsets.)"""

    def __init__(self, d_model: int, num_poses: int, dropout: float):
        super().__init__()
        self.point_weights = nn.Linear(d_model, num_poses)
        self.value = nn.Linear(d_model, d_model)  # the original's 3×3 value convolution, as a 1×1
        self.output = nn.Linear(d_model, d_model)
        self.dropout = nn.Dropout(dropout)
        nn.init.zeros_(self.point_weights.weight)  # uniform weights over the waypoints at the start
        nn.init.zeros_(self.point_weights.bias)
        nn.init.xavier_uniform_(self.output.weight)
        nn.init.zeros_(self.output.bias)

    def values(self, bev: torch.Tensor) -> torch.Tensor:
        """``(B, d, H, W)`` values of the channel-last map ``bev (B, H, W, d)``; they depend on the
        perception only, so they are computed once for every denoising step."""
        return F.relu(self.value(bev)).permute(0, 3, 1, 2)

    def forward(self, queries: torch.Tensor, waypoints: torch.Tensor, values: torch.Tensor) -> torch.Tensor:
        """``queries (B, K, d)``, ``waypoints (B, K, P, 2)`` (x, y) in metres, ``values (B, d, H, W)`` with
        rows x ascending and columns y ascending over ±32 m: grid_sample's width axis is y, its height x."""
        grid = waypoints.flip(-1) / BEV_HALF_EXTENT_M
        sampled = F.grid_sample(values, grid, mode="bilinear", padding_mode="zeros", align_corners=False)
        weights = self.point_weights(queries).softmax(dim=-1)  # (B, K, P)
        pooled = (sampled * weights[:, None]).sum(dim=-1).transpose(1, 2)  # (B, K, d)
        return queries + self.dropout(self.output(pooled))


class CascadeLayer(nn.Module):
    """One layer of DiffusionDrive's cascade (``CustomTransformerDecoderLayer`` with its
    ``DiffMotionPlanningRefinementModule``); returns poses ``(B, K, P, 3)`` and score logits ``(B, K)``."""

    def __init__(self, config: DiffusionDriveConfig, d_model: int):
        super().__init__()
        self.num_poses = config.num_poses
        self.bev_attention = (
            WaypointBevAttention(d_model, config.num_poses, config.dropout)
            if config.bev_grid_sampling
            else None
        )
        self.agent_attention = MultiHeadAttention(d_model, config.num_heads, config.dropout)
        self.ego_attention = MultiHeadAttention(d_model, config.num_heads, config.dropout)
        self.agent_norm, self.ego_norm, self.ffn_norm = (nn.LayerNorm(d_model) for _ in range(3))
        self.dropout = nn.Dropout(config.dropout)
        self.ffn = nn.Sequential(
            nn.Linear(d_model, config.ffn_dim), nn.ReLU(), nn.Linear(config.ffn_dim, d_model)
        )
        self.time_modulation = nn.Sequential(nn.Mish(), nn.Linear(d_model, 2 * d_model))
        self.score_head = nn.Sequential(
            *_linear_relu_norm(d_model, d_model), *_linear_relu_norm(d_model, d_model), nn.Linear(d_model, 1)
        )
        nn.init.constant_(self.score_head[-1].bias, -math.log((1 - config.score_prior) / config.score_prior))
        self.offset_head = nn.Sequential(
            nn.Linear(d_model, d_model),
            nn.ReLU(),
            nn.Linear(d_model, d_model),
            nn.ReLU(),
            nn.Linear(d_model, config.num_poses * 3),
        )

    def forward(
        self,
        queries: torch.Tensor,
        waypoints: torch.Tensor,
        bev_values: torch.Tensor | None,
        agent_queries: torch.Tensor,
        ego_query: torch.Tensor,
        time: torch.Tensor,
    ) -> tuple[torch.Tensor, torch.Tensor]:
        x = queries if self.bev_attention is None else self.bev_attention(queries, waypoints, bev_values)
        x = self.agent_norm(x + self.dropout(self.agent_attention(x, agent_queries)))
        x = self.ego_norm(x + self.dropout(self.ego_attention(x, ego_query)))
        x = self.ffn_norm(self.ffn(x))  # no residual around the FFN: the original's quirk, kept
        scale, shift = self.time_modulation(time).chunk(2, dim=-1)
        x = x * (1 + scale) + shift
        logits = self.score_head(x).squeeze(-1)
        offsets = self.offset_head(x).unflatten(-1, (self.num_poses, 3))
        xy = waypoints + offsets[..., :2]
        heading = offsets[..., 2:].tanh() * math.pi
        return torch.cat([xy, heading], dim=-1), logits


class DiffusionDriveHead(nn.Module):
    """Anchors, normalisation, schedule and cascade. Buffers (saved in the state dict, so in every
    checkpoint): ``anchors (K, P, 2)`` in metres, ``trajectory_min``/``trajectory_max (2,)`` of (x, y), and
    ``statistics_fitted`` (whether `fit_data_statistics` has set them)."""

    def __init__(self, config: DiffusionDriveConfig):
        super().__init__()
        self.config = config
        d_model = config.perception.d_model
        self.register_buffer("anchors", torch.zeros(config.num_anchors, config.num_poses, 2))
        self.register_buffer("trajectory_min", -torch.ones(2))
        self.register_buffer("trajectory_max", torch.ones(2))
        self.register_buffer("statistics_fitted", torch.tensor(False))
        self.schedule = diffusiondrive_schedule(config)
        self.inference_timesteps = inference_timesteps(
            config.num_inference_steps, config.inference_timestep_span
        )

        self.anchor_encoder = nn.Sequential(
            *_linear_relu_norm(config.num_poses * 2 * config.sine_dim_per_coordinate, d_model),
            nn.Linear(d_model, d_model),
        )
        time_hidden = config.time_embedding_ratio * d_model
        self.time_mlp = nn.Sequential(
            nn.Linear(d_model, time_hidden), nn.Mish(), nn.Linear(time_hidden, d_model)
        )
        bev_channels = d_model + config.perception.topdown_channels
        self.bev_projection = (
            nn.Sequential(nn.Linear(bev_channels, d_model), nn.ReLU(), nn.LayerNorm(d_model))
            if config.bev_grid_sampling
            else None
        )
        self.layers = nn.ModuleList(CascadeLayer(config, d_model) for _ in range(config.num_cascade_layers))

    # --- data statistics --------------------------------------------------------------------------------
    def fit_data_statistics(self, trajectories: np.ndarray) -> None:
        """Anchors = k-means centres of the flattened (x, y) futures ``(N, P, 3)``; normalisation range =
        their min/max per axis. Called on the train split only (agents.md §8.4: no test leakage)."""
        xy = np.asarray(trajectories, dtype=np.float64)[..., :2]
        c = self.config
        centres = kmeans(
            xy.reshape(len(xy), -1), c.num_anchors, c.kmeans_restarts, c.kmeans_iterations, c.kmeans_seed
        )
        self.anchors.copy_(torch.from_numpy(centres.reshape(c.num_anchors, c.num_poses, 2)))
        self.trajectory_min.copy_(torch.from_numpy(xy.reshape(-1, 2).min(axis=0)))
        self.trajectory_max.copy_(torch.from_numpy(xy.reshape(-1, 2).max(axis=0)))
        self.statistics_fitted.fill_(True)

    def normalise(self, xy: torch.Tensor) -> torch.Tensor:
        return 2 * (xy - self.trajectory_min) / (self.trajectory_max - self.trajectory_min) - 1

    def denormalise(self, xy: torch.Tensor) -> torch.Tensor:
        return (xy + 1) / 2 * (self.trajectory_max - self.trajectory_min) + self.trajectory_min

    # --- decoding ---------------------------------------------------------------------------------------
    def bev_values(self, perception: Mapping[str, torch.Tensor]) -> list[torch.Tensor | None]:
        """Each layer's values ``(B, d, 32, 32)`` of the map the cascade samples: the 64 BEV keys *with*
        their positions (as the original, which upsamples its keys) bilinearly upsampled to the top-down
        map's 32×32 and concatenated with it, then a per-pixel Linear + ReLU + LayerNorm (the original's
        ``bev_proj``). ``None`` per layer without BEV sampling."""
        if self.bev_projection is None:
            return [None] * len(self.layers)
        topdown = perception["bev_topdown"].permute(0, 2, 3, 1)  # channel-last (B, 32, 32, c)
        keys = perception["bev_tokens"]  # (B, 64, d) on the 8×8 grid
        linear, activation_and_norm = self.bev_projection[0], self.bev_projection[1:]
        # Linear(upsample(keys) ⊕ topdown) = upsample(W_keys · keys) + W_topdown · topdown + b: bilinear
        # upsampling is linear with weights summing to 1, so the keys are projected on their 64 cells
        # first, not on the 1,024 pixels (the same function, a sixteenth of the keys' arithmetic)
        d_model = keys.shape[-1]
        projected_keys = F.linear(keys, linear.weight[:, :d_model]).transpose(1, 2)
        projected_keys = projected_keys.unflatten(-1, perception["bev_map"].shape[-2:])
        projected_keys = F.interpolate(
            projected_keys, size=topdown.shape[1:3], mode="bilinear", align_corners=False
        )
        bev = projected_keys.permute(0, 2, 3, 1) + F.linear(topdown, linear.weight[:, d_model:], linear.bias)
        bev = activation_and_norm(bev)
        return [layer.bev_attention.values(bev) for layer in self.layers]

    def decode(
        self,
        noisy_xy: torch.Tensor,
        timesteps: torch.Tensor,
        perception: Mapping[str, torch.Tensor],
        bev_values: list[torch.Tensor | None],
    ) -> list[tuple[torch.Tensor, torch.Tensor]]:
        """Every cascade layer's (poses ``(B, K, P, 3)``, logits ``(B, K)``) for noisy trajectories
        ``(B, K, P, 2)`` in metres at integer ``timesteps (B,)``."""
        queries = self.anchor_encoder(
            waypoint_sine_embedding(noisy_xy, self.config.sine_dim_per_coordinate).flatten(-2)
        )
        time = self.time_mlp(timestep_embedding(timesteps, queries.shape[-1]))[:, None]
        ego_query = perception["ego_query"][:, None]
        waypoints, outputs = noisy_xy, []
        for layer, values in zip(self.layers, bev_values, strict=True):
            poses, logits = layer(queries, waypoints, values, perception["agent_queries"], ego_query, time)
            outputs.append((poses, logits))
            waypoints = poses[..., :2].detach()  # layer 2 refines layer 1's waypoints without a gradient path
        return outputs

    def forward(
        self,
        perception: Mapping[str, torch.Tensor],
        generators: Sequence[torch.Generator] | None,
        training: bool,
    ) -> dict[str, torch.Tensor]:
        """Training (``training``): one forward pass from the anchors noised at t ~ U[0, limit) per sample,
        returning every layer's modes for the loss. Otherwise DiffusionDrive's inference (`infer`).

        Noise and timesteps come from ``generators`` (one per sample, CPU), so a sample's result does not
        depend on its batch; without them, from torch's global generator."""
        batch, device = perception["ego_query"].shape[0], perception["ego_query"].device
        noise = _per_sample(generators, batch, lambda g: torch.randn(self.anchors.shape, generator=g))
        if not training:
            return self.infer(perception, noise)
        noise = noise.to(device)
        clean = self.normalise(self.anchors).expand(batch, -1, -1, -1)
        limit = self.config.train_timestep_limit
        timesteps = _per_sample(generators, batch, lambda g: torch.randint(0, limit, (), generator=g))
        noisy = self.schedule.add_noise(clean, noise, timesteps).clamp(-1.0, 1.0)
        bev_values = self.bev_values(perception)
        layers = self.decode(self.denormalise(noisy), timesteps.to(device), perception, bev_values)
        poses, logits = layers[-1]
        return {
            "cascade_trajectories": torch.stack([p for p, _ in layers], dim=1),  # (B, L, K, P, 3)
            "cascade_score_logits": torch.stack([s for _, s in layers], dim=1),  # (B, L, K)
            **_driven_mode(poses, logits),
        }

    def infer(self, perception: Mapping[str, torch.Tensor], noise: torch.Tensor) -> dict[str, torch.Tensor]:
        """DiffusionDrive's inference from the anchor noise ``(B, K, P, 2)``: anchors noised at t =
        `anchor_noise_timestep`, then a DDIM step at each of `self.inference_timesteps`; the top-scoring
        mode is driven."""
        batch, device = noise.shape[0], perception["ego_query"].device
        bev_values = self.bev_values(perception)
        clean = self.normalise(self.anchors).expand(batch, -1, -1, -1)
        sample = self.schedule.add_noise(clean, noise.to(device), self.config.anchor_noise_timestep)
        for t in self.inference_timesteps:
            timesteps = torch.full((batch,), t, dtype=torch.long, device=device)
            poses, logits = self.decode(
                self.denormalise(sample.clamp(-1.0, 1.0)), timesteps, perception, bev_values
            )[-1]
            sample = denoising_step(self.schedule, sample, self.normalise(poses[..., :2]), t)
        return _driven_mode(poses, logits)


def _driven_mode(poses: torch.Tensor, logits: torch.Tensor) -> dict[str, torch.Tensor]:
    """The plan outputs of the last layer's modes ``(B, K, P, 3)``: the top-scoring one is driven."""
    best = logits.argmax(dim=-1)
    return {  # the keys of navsim_lite.agent.PLAN_OUTPUTS
        "trajectory": poses[torch.arange(len(poses), device=poses.device), best],
        "trajectories": poses,
        "scores": logits.sigmoid(),
    }


def _per_sample(generators: Sequence[torch.Generator] | None, batch: int, draw) -> torch.Tensor:
    if generators is None:
        return torch.stack([draw(None) for _ in range(batch)])
    if len(generators) != batch:
        raise ValueError(f"{len(generators)} generators for a batch of {batch}")
    return torch.stack([draw(g) for g in generators])


class DiffusionDriveModel(nn.Module):
    """Perception trunk + DiffusionDrive head; the predictions hold both (the losses need both)."""

    def __init__(self, config: DiffusionDriveConfig):
        super().__init__()
        self.perception = Perception(config.perception)
        self.head = DiffusionDriveHead(config)

    def fit_data_statistics(self, trajectories: np.ndarray) -> None:
        """Anchors (k-means) and normalisation range (min/max) from the train split's trajectories."""
        self.head.fit_data_statistics(trajectories)

    def forward(
        self,
        features: Mapping[str, torch.Tensor],
        targets: Mapping[str, torch.Tensor] | None = None,
        generators: Sequence[torch.Generator] | None = None,
    ) -> dict[str, torch.Tensor]:
        """With ``targets``: one pass from anchors noised at t < 50 (the cascade's modes, for the loss);
        without: the 2-step inference. The noise of sample i comes from ``generators[i]``."""
        perception = self.perception(features)
        return {**perception, **self.head(perception, generators, training=targets is not None)}

    def plan(self, features: Mapping[str, torch.Tensor], noise: torch.Tensor) -> dict[str, torch.Tensor]:
        """The plan alone (what eval drives) from the start noise as drawn, ``(B, 1, K, P, 2)``
        (`start_noise_draws`): the eval-mode `forward` with the noise given; the ONNX export's graph."""
        return self.head.infer(self.perception(features), noise[:, 0])

    @property
    def start_noise_draws(self) -> tuple[int, tuple[int, ...]]:
        """Per token one draw of the anchors' shape ``(K, P, 2)`` from its generator."""
        return 1, tuple(self.head.anchors.shape)
