"""Noise schedules and the deterministic DDIM update shared by the diffusion planners (DiffusionDrive:
scaled-linear betas over 1000 steps; DiffE2E: squared-cosine betas over 100 steps).

Written from the formulas (DDPM, Ho et al. 2020; improved DDPM's cosine schedule, Nichol & Dhariwal 2021;
DDIM, Song et al. 2021) with the conventions of the `diffusers` schedulers both originals were trained
with, so that timesteps mean the same: ``t`` runs over ``0 .. T-1``, ``alpha_bar[t] = prod_{i <= t} (1 -
beta_i)``, and the step after the last one (``t_prev = -1``) has ``alpha_bar = 1`` (diffusers'
``set_alpha_to_one``). Everything is computed in float64 and cast to the sample's dtype where applied.
"""

from __future__ import annotations

import math

import torch

from navsim_lite.agents.perception.config import TimestepSpacing

FINAL_TIMESTEP = -1  # "after the last step": alpha_bar = 1, the clean sample


def scaled_linear_betas(num_steps: int, beta_start: float = 1e-4, beta_end: float = 0.02) -> torch.Tensor:
    """Betas whose square roots are evenly spaced (diffusers' ``scaled_linear``; DiffusionDrive)."""
    return torch.linspace(beta_start**0.5, beta_end**0.5, num_steps, dtype=torch.float64) ** 2


def squared_cosine_betas(num_steps: int, max_beta: float = 0.999) -> torch.Tensor:
    """Betas of the cosine schedule ``alpha_bar(s) = cos²((s + 0.008) / 1.008 · π/2)`` on ``s = t / T``,
    each capped at ``max_beta`` (diffusers' ``squaredcos_cap_v2``; Diffusion Policy, DiffE2E). The cap only
    bites on the last step, where the uncapped beta is 1."""

    def alpha_bar(s: float) -> float:
        return math.cos((s + 0.008) / 1.008 * math.pi / 2) ** 2

    betas = [
        min(1 - alpha_bar((i + 1) / num_steps) / alpha_bar(i / num_steps), max_beta) for i in range(num_steps)
    ]
    return torch.tensor(betas, dtype=torch.float64)


class DiffusionSchedule:
    """Forward noising ``x_t = sqrt(ᾱ_t) x_0 + sqrt(1 - ᾱ_t) ε`` and the DDIM reverse step (η = 0)."""

    def __init__(self, betas: torch.Tensor):
        if betas.ndim != 1 or not ((betas > 0) & (betas < 1)).all():
            raise ValueError("betas must be a 1-d tensor with values in (0, 1)")
        self.betas = betas.to(torch.float64)
        self.alphas_cumprod = torch.cumprod(1 - self.betas, dim=0)

    @property
    def num_train_steps(self) -> int:
        return len(self.betas)

    def alpha_bar(self, t: torch.Tensor | int) -> torch.Tensor:
        """``ᾱ_t`` (float64) for an integer timestep or a tensor of them; ``t = -1`` gives 1."""
        t = torch.as_tensor(t, dtype=torch.long)
        if ((t < FINAL_TIMESTEP) | (t >= self.num_train_steps)).any():
            raise ValueError(f"timesteps must lie in [-1, {self.num_train_steps - 1}]")
        padded = torch.cat([torch.ones(1, dtype=torch.float64), self.alphas_cumprod])
        return padded[t + 1]

    def _coefficients(self, t, like: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """``sqrt(ᾱ_t)`` and ``sqrt(1 - ᾱ_t)`` shaped to broadcast against ``like`` (batch axis first)."""
        alpha_bar = self.alpha_bar(t)
        alpha_bar = alpha_bar.reshape(alpha_bar.shape + (1,) * (like.ndim - alpha_bar.ndim))
        return alpha_bar.sqrt().to(like.dtype), (1 - alpha_bar).sqrt().to(like.dtype)

    def add_noise(self, x0: torch.Tensor, noise: torch.Tensor, t) -> torch.Tensor:
        """``x_t`` from the clean sample; ``t`` is an int or one timestep per batch row."""
        signal, sigma = self._coefficients(t, x0)
        return signal * x0 + sigma * noise

    def x0_from_epsilon(self, x_t: torch.Tensor, epsilon: torch.Tensor, t) -> torch.Tensor:
        signal, sigma = self._coefficients(t, x_t)
        return (x_t - sigma * epsilon) / signal

    def epsilon_from_x0(self, x_t: torch.Tensor, x0: torch.Tensor, t) -> torch.Tensor:
        signal, sigma = self._coefficients(t, x_t)
        return (x_t - signal * x0) / sigma

    def inference_timesteps(self, num_steps: int, spacing: TimestepSpacing = "trailing") -> list[int]:
        """The timesteps a sampler of ``num_steps`` steps visits, noisiest first (diffusers' spacings).

        ``trailing`` starts at ``T - 1``, the level the pure-noise start was trained at (T = 100, 2 steps:
        99, 49); ``leading`` starts at ``(num_steps - 1) · T // num_steps`` (T = 100, 2 steps: 50, 0), so
        its first call sees pure noise labelled as a less noisy level.
        """
        if not 1 <= num_steps <= self.num_train_steps:
            raise ValueError(f"num_steps must lie in [1, {self.num_train_steps}], got {num_steps}")
        total = self.num_train_steps
        if spacing == "trailing":
            steps = [round(total - i * total / num_steps) - 1 for i in range(num_steps)]
        elif spacing == "leading":
            steps = [i * (total // num_steps) for i in reversed(range(num_steps))]
        else:
            raise ValueError(f"unknown timestep spacing {spacing!r} (trailing, leading)")
        return steps

    def ddim_step(
        self,
        x_t: torch.Tensor,
        x0: torch.Tensor,
        t,
        t_prev,
        clip: float | None = None,
    ) -> torch.Tensor:
        """One deterministic DDIM step (η = 0) from level ``t`` to ``t_prev`` given the model's clean-sample
        estimate ``x0``: ``x_prev = sqrt(ᾱ_prev) x̂0 + sqrt(1 - ᾱ_prev) ε̂``.

        As in diffusers, ``ε̂`` is derived from the unclipped estimate and only ``x̂0`` is clipped to
        ``[-clip, clip]`` (``clip=None``: no clipping). ``t_prev = -1`` returns ``x̂0`` itself.
        """
        epsilon = self.epsilon_from_x0(x_t, x0, t)
        if clip is not None:
            x0 = x0.clamp(-clip, clip)
        signal_prev, sigma_prev = self._coefficients(t_prev, x_t)
        return signal_prev * x0 + sigma_prev * epsilon


__all__ = [
    "FINAL_TIMESTEP",
    "DiffusionSchedule",
    "TimestepSpacing",
    "scaled_linear_betas",
    "squared_cosine_betas",
]
