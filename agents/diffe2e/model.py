"""The tiny DiffE2E network (paper §3.2; agents.md §5.2-5.5, §8.5): the shared perception trunk, the
global condition and the hybrid diffusion/supervision decoder.

Condition C̃ (paper eq. 4): the 64 BEV tokens of the trunk, one global token pooled from the BEV and image
tokens, the 16 image-grid tokens, a goal token and a timestep token, each with a learned position. NAVSIM
has no target point, so the goal token is a Linear of the 8-d status (driving command one-hot, velocity,
acceleration), as agents.md §5.2 suggests.

Decoder (paper eq. 5-8): the noisy trajectory's 8 waypoint tokens (Linear of the normalised x, y, heading)
and the explicit query tokens (speed class, speed value) with learned positions go through pre-norm
transformer decoder layers: joint self-attention, cross-attention to C̃, FFN. The waypoint tokens are read
out into the trajectory (a GRU, or a Linear per token), the explicit tokens into the speed-class logits and
the speed.

Trajectories are normalised per coordinate to [-1, 1] by the train split's min/max (fitted by
`fit_data_statistics`, kept as buffers so that they travel in the checkpoint).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence

import numpy as np
import torch
from torch import nn

from navsim_lite.agent import PLAN_OUTPUTS
from navsim_lite.agents.diffe2e.config import DiffE2EConfig
from navsim_lite.agents.diffe2e.loss import NUM_SPEED_CLASSES, speed_class_weights
from navsim_lite.agents.diffe2e.schedule import (
    build_schedule,
    draw_start_noise,
    draw_training_noise,
    sampling_steps,
)
from navsim_lite.agents.perception.attention import DecoderLayer, TransformerDecoder
from navsim_lite.agents.perception.decoder import Perception

POSE_DIM = 3  # x, y, heading
POSITION_STD = 0.02  # ours: learned positions and query tokens start N(0, 0.02²) (GPT-style)


def _learned(*shape: int) -> nn.Parameter:
    return nn.Parameter(torch.randn(*shape) * POSITION_STD)


def sinusoidal_embedding(timesteps: torch.Tensor, dim: int, max_period: float = 10_000.0) -> torch.Tensor:
    """``(B,)`` integer timesteps -> ``(B, dim)``: [sin, cos] at geometrically spaced frequencies (DDPM)."""
    half = dim // 2
    frequencies = torch.exp(-math.log(max_period) * torch.arange(half, device=timesteps.device) / half)
    angles = timesteps.float()[:, None] * frequencies[None]
    return torch.cat([angles.sin(), angles.cos()], dim=-1)


class ConditionEncoder(nn.Module):
    """C̃: ``[bev (64), global (1), image (16), goal (1), timestep (1)] + positions`` -> ``(B, 83, d)``;
    without diffusion (``full_supervision``) there is no timestep token (82)."""

    def __init__(self, config: DiffE2EConfig, num_bev_tokens: int, num_image_tokens: int):
        super().__init__()
        d_model = config.perception.d_model
        # ours: the paper's "global semantic representation" is the mean of the BEV tokens and the mean
        # of the image tokens, joined and projected
        self.global_projection = nn.Linear(2 * d_model, d_model)
        self.goal_projection = nn.Linear(config.perception.status_dim, d_model)  # paper's f_goal
        self.with_timestep = config.decoder_mode != "full_supervision"
        self.timestep_mlp = None
        if self.with_timestep:
            hidden = config.timestep_mlp_ratio * d_model
            self.timestep_mlp = nn.Sequential(
                nn.Linear(d_model, hidden), nn.SiLU(), nn.Linear(hidden, d_model)
            )
        length = num_bev_tokens + 1 + num_image_tokens + 1 + int(self.with_timestep)
        self.position = _learned(1, length, d_model)

    def scene_tokens(self, perception: Mapping[str, torch.Tensor], status: torch.Tensor) -> torch.Tensor:
        """The tokens that do not depend on the timestep (computed once per sampler run)."""
        bev, image = perception["bev_tokens"], perception["image_tokens"]
        pooled = torch.cat([bev.mean(dim=1), image.mean(dim=1)], dim=-1)
        global_token = self.global_projection(pooled)[:, None]
        goal_token = self.goal_projection(status)[:, None]
        return torch.cat([bev, global_token, image, goal_token], dim=1)

    def forward(self, scene_tokens: torch.Tensor, timesteps: torch.Tensor | None) -> torch.Tensor:
        tokens = scene_tokens
        if self.timestep_mlp is not None:
            embedding = sinusoidal_embedding(timesteps, scene_tokens.shape[-1])
            tokens = torch.cat([tokens, self.timestep_mlp(embedding)[:, None]], dim=1)
        return tokens + self.position


class GRUReadout(nn.Module):
    """TransFuser-style autoregressive waypoint decoder over the waypoint tokens (agents.md §5.3
    assumption): hidden state = their mean; step k reads token k and the previous waypoint and adds an
    increment to it. Starts from the ego origin (in normalised coordinates)."""

    def __init__(self, d_model: int):
        super().__init__()
        self.cell = nn.GRUCell(d_model + POSE_DIM, d_model)
        self.increment = nn.Linear(d_model, POSE_DIM)

    def forward(self, tokens: torch.Tensor, origin: torch.Tensor) -> torch.Tensor:
        hidden = tokens.mean(dim=1)
        waypoint = origin.expand(len(tokens), POSE_DIM)
        waypoints = []
        for k in range(tokens.shape[1]):
            hidden = self.cell(torch.cat([tokens[:, k], waypoint], dim=-1), hidden)
            waypoint = waypoint + self.increment(hidden)
            waypoints.append(waypoint)
        return torch.stack(waypoints, dim=1)


class LinearReadout(nn.Module):
    """The "w/o GRU" ablation: each waypoint token is mapped to its (normalised) pose on its own."""

    def __init__(self, d_model: int):
        super().__init__()
        self.pose = nn.Linear(d_model, POSE_DIM)

    def forward(self, tokens: torch.Tensor, origin: torch.Tensor) -> torch.Tensor:
        return self.pose(tokens)


class HybridDecoder(nn.Module):
    """``(noisy normalised trajectory (B, 8, 3) or None, condition (B, L, d))`` -> the read-out
    ``(B, 8, 3)`` (x0 or ε, normalised) and, with explicit tokens, ``speed_logits (B, 4)`` and
    ``speed (B,)``."""

    def __init__(self, config: DiffE2EConfig):
        super().__init__()
        d_model, num_poses = config.perception.d_model, config.num_poses
        self.num_poses = num_poses
        self.diffusion = config.decoder_mode != "full_supervision"
        self.explicit = config.decoder_mode != "full_diffusion"
        num_explicit = 2 if self.explicit else 0  # speed class, speed value
        # paper's f_enc of the noisy waypoints; without diffusion the waypoint tokens are learned queries
        self.waypoint_embedding = nn.Linear(POSE_DIM, d_model) if self.diffusion else None
        self.waypoint_queries = None if self.diffusion else _learned(1, num_poses, d_model)
        self.explicit_queries = _learned(1, num_explicit, d_model) if self.explicit else None  # paper's q_0
        self.position = _learned(1, num_poses + num_explicit, d_model)  # paper's E^Z_pos
        self.layers = TransformerDecoder(
            lambda: DecoderLayer(d_model, config.decoder_heads, config.decoder_ffn, norm_first=True),
            config.decoder_layers,
            norm=nn.LayerNorm(d_model),
        )
        self.readout = GRUReadout(d_model) if config.gru_readout else LinearReadout(d_model)
        if self.explicit:
            self.speed_class_head = nn.Linear(d_model, NUM_SPEED_CLASSES)
            self.speed_head = nn.Linear(d_model, 1)

    @property
    def num_tokens(self) -> int:
        return self.position.shape[1]

    def tokens(self, noisy: torch.Tensor | None, batch_size: int) -> torch.Tensor:
        """Z_in: ``[waypoint tokens (8), explicit tokens (2)] + positions``."""
        if self.waypoint_embedding is not None:
            parts = [self.waypoint_embedding(noisy)]
        else:
            parts = [self.waypoint_queries.expand(batch_size, -1, -1)]
        if self.explicit_queries is not None:
            parts.append(self.explicit_queries.expand(batch_size, -1, -1))
        return torch.cat(parts, dim=1) + self.position

    def forward(
        self, noisy: torch.Tensor | None, condition: torch.Tensor, origin: torch.Tensor
    ) -> dict[str, torch.Tensor]:
        output = self.layers(self.tokens(noisy, len(condition)), condition)
        waypoint_tokens, explicit_tokens = output[:, : self.num_poses], output[:, self.num_poses :]
        decoded = {"readout": self.readout(waypoint_tokens, origin)}
        if self.explicit:
            decoded["speed_logits"] = self.speed_class_head(explicit_tokens[:, 0])
            decoded["speed"] = self.speed_head(explicit_tokens[:, 1]).squeeze(-1)
        return decoded


class DiffE2EModel(nn.Module):
    """``features`` -> predictions: ``trajectory (B, 8, 3)`` (plus ``trajectories (B, K, 8, 3)`` and
    ``scores (B, K)`` when ``num_samples > 1``), the explicit heads, and the perception outputs.

    With ``targets`` the training pass is added: a timestep and noise per sample, one decoder call, and
    ``denoiser_output``/``denoiser_target`` (normalised) for the reconstruction loss. In training mode
    ``trajectory`` is that call's clean estimate; in eval mode it is always the DDIM sampler's plan, drawn
    from each generator before the training noise, so validation plans equal evaluation plans.
    """

    def __init__(self, config: DiffE2EConfig):
        super().__init__()
        if not config.perception.image_tokens:
            raise ValueError("DiffE2E's condition reads the image grid: set perception.image_tokens=true")
        if config.num_samples < 1:
            raise ValueError(f"num_samples is {config.num_samples}, expected >= 1")
        self.config = config
        self.perception = Perception(config.perception)
        num_bev_tokens = self.perception.bev_position.shape[1]
        num_image_tokens = math.prod(config.perception.image_anchor)  # the final 2×8 image grid
        self.condition = ConditionEncoder(config, num_bev_tokens, num_image_tokens)
        self.decoder = HybridDecoder(config)
        self.schedule = build_schedule(config)
        self.perception_frozen = False
        # fitted on the train split (`fit_data_statistics`); identity range and equal weights until then
        self.register_buffer("trajectory_low", -torch.ones(3))
        self.register_buffer("trajectory_high", torch.ones(3))
        self.register_buffer("speed_class_weights", torch.ones(NUM_SPEED_CLASSES))
        self.register_buffer("statistics_fitted", torch.tensor(False))

    # --- data statistics --------------------------------------------------------------------------------
    def fit_data_statistics(self, trajectories: np.ndarray) -> None:
        """Per-coordinate min/max of the train trajectories ``(N, 8, 3)`` and inverse-frequency weights of
        their speed classes."""
        trajectories = np.asarray(trajectories, dtype=np.float64)
        expected = (self.config.num_poses, 3)
        if trajectories.ndim != 3 or trajectories.shape[1:] != expected or not len(trajectories):
            raise ValueError(f"trajectories have shape {trajectories.shape}, expected (N, {expected[0]}, 3)")
        flat = trajectories.reshape(-1, 3)
        self.trajectory_low.copy_(torch.from_numpy(flat.min(axis=0)))
        self.trajectory_high.copy_(torch.from_numpy(flat.max(axis=0)))
        self.speed_class_weights.copy_(speed_class_weights(torch.from_numpy(trajectories), self.config))
        self.statistics_fitted.fill_(True)

    def normalise(self, trajectory: torch.Tensor) -> torch.Tensor:
        span = (self.trajectory_high - self.trajectory_low).clamp(min=1e-6)
        return 2 * (trajectory - self.trajectory_low) / span - 1

    def denormalise(self, normalised: torch.Tensor) -> torch.Tensor:
        return (normalised + 1) / 2 * (self.trajectory_high - self.trajectory_low) + self.trajectory_low

    # --- stages -----------------------------------------------------------------------------------------
    def freeze_perception(self, frozen: bool) -> None:
        """Stage 2: no gradients into the trunk, and the trunk in eval mode whatever `train()` is told.

        The trunk's image-token projection stays trainable: only this head reads it, so stage 1 (the
        perception losses) never trains it, and freezing it too would leave it at its random start."""
        self.perception_frozen = frozen
        self.perception.requires_grad_(not frozen)
        self.perception.image_projection.requires_grad_(True)
        self.train(self.training)

    def train(self, mode: bool = True) -> DiffE2EModel:
        super().train(mode)
        if self.perception_frozen:
            self.perception.eval()
        return self

    # --- forward ----------------------------------------------------------------------------------------
    def forward(
        self,
        features: Mapping[str, torch.Tensor],
        targets: Mapping[str, torch.Tensor] | None = None,
        generators: Sequence[torch.Generator] | None = None,
    ) -> dict[str, torch.Tensor]:
        perception = self.perception(features)  # frozen: autograd records only the image projection
        scene_tokens = self.condition.scene_tokens(perception, features["status"])
        predictions: dict[str, torch.Tensor] = dict(perception)
        if not self.training:
            predictions.update(
                self._sample(scene_tokens, self.draw_start_noise(generators, len(scene_tokens)))
            )
        if targets is not None:
            training_pass = self._training_pass(scene_tokens, targets["trajectory"], generators)
            one_call_plan = training_pass.pop("trajectory")
            if self.training:
                predictions["trajectory"] = one_call_plan
            predictions.update(training_pass)
        return predictions

    def plan(
        self, features: Mapping[str, torch.Tensor], noise: torch.Tensor | None
    ) -> dict[str, torch.Tensor]:
        """The sampler's plan alone (what eval drives): ``trajectory (B, 8, 3)``, plus ``trajectories`` and
        ``scores`` when ``num_samples > 1``, from the start noise as drawn, ``(B, K, 8, 3)``
        (`start_noise_draws`; None without diffusion).
        The eval-mode `forward` is this with the noise drawn from the generators; the ONNX export is this
        graph, with the noise an input."""
        perception = self.perception(features)
        scene_tokens = self.condition.scene_tokens(perception, features["status"])
        planned = self._sample(scene_tokens, noise)
        return {key: planned[key] for key in PLAN_OUTPUTS if key in planned}

    @property
    def start_noise_draws(self) -> tuple[int, tuple[int, int]] | None:
        """Per token ``num_samples`` draws of (poses, 3) from its generator (`draw_start_noise`), or None
        when the decoder does not diffuse."""
        return (self.config.num_samples, (self.config.num_poses, 3)) if self.decoder.diffusion else None

    def draw_start_noise(self, generators: Sequence[torch.Generator] | None, batch_size: int):
        draws = self.start_noise_draws
        return None if draws is None else draw_start_noise(generators, batch_size, *draws)

    @property
    def _origin(self) -> torch.Tensor:
        return self.normalise(torch.zeros(3, device=self.trajectory_low.device))

    def _clean_estimate(self, readout: torch.Tensor, noisy: torch.Tensor | None, timesteps) -> torch.Tensor:
        if self.config.prediction_type == "epsilon" and noisy is not None:
            return self.schedule.x0_from_epsilon(noisy, readout, timesteps)
        return readout

    def _training_pass(self, scene_tokens, trajectory, generators) -> dict[str, torch.Tensor]:
        """One decoder call on the GT trajectory noised at a random timestep (or, without diffusion, on
        the learned queries), with the read-out's target: the clean trajectory, or the noise for ε."""
        if not self.statistics_fitted:
            raise RuntimeError("DiffE2E trains on normalised trajectories: call fit_data_statistics first")
        clean = self.normalise(trajectory)
        noisy = timesteps = None
        target = clean
        if self.decoder.diffusion:
            timesteps, noise = draw_training_noise(
                generators, len(clean), self.schedule.num_train_steps, tuple(clean.shape[1:])
            )
            timesteps, noise = timesteps.to(clean.device), noise.to(clean)
            noisy = self.schedule.add_noise(clean, noise, timesteps)
            if self.config.prediction_type == "epsilon":
                target = noise
        decoded = self.decoder(noisy, self.condition(scene_tokens, timesteps), self._origin)
        readout = decoded.pop("readout")
        return {
            "trajectory": self.denormalise(self._clean_estimate(readout, noisy, timesteps)),
            "denoiser_output": readout,
            "denoiser_target": target,
            **decoded,
        }

    def _sample(self, scene_tokens, noise: torch.Tensor | None) -> dict[str, torch.Tensor]:
        """DDIM (η = 0) from the pure Gaussian ``noise (B, K, 8, 3)``; K samples per token decoded as one
        batch of B·K."""
        batch_size, num_samples = len(scene_tokens), self.config.num_samples
        repeated = scene_tokens.repeat_interleave(num_samples, dim=0)
        if self.decoder.diffusion:
            sample = noise.flatten(0, 1).to(scene_tokens)
            for t, t_prev in sampling_steps(self.schedule, self.config):
                timesteps = torch.full((len(repeated),), t, dtype=torch.long, device=scene_tokens.device)
                decoded = self.decoder(sample, self.condition(repeated, timesteps), self._origin)
                clean = self._clean_estimate(decoded["readout"], sample, t)
                sample = self.schedule.ddim_step(sample, clean, t, t_prev, self.config.clip_sample)
        else:
            decoded = self.decoder(None, self.condition(repeated, None), self._origin)
            sample = decoded["readout"]
        plans = self.denormalise(sample).unflatten(0, (batch_size, num_samples))
        predictions = {"trajectory": plans[:, 0]}
        # the explicit heads of the last decoder call, for the first sample of each token
        for key in ("speed_logits", "speed"):
            if key in decoded:
                predictions[key] = decoded[key].unflatten(0, (batch_size, num_samples))[:, 0]
        if num_samples > 1:
            predictions["trajectories"] = plans
            predictions["scores"] = torch.full((batch_size, num_samples), 1.0 / num_samples).to(plans)
        return predictions
