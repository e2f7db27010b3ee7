"""DiffusionDrive's use of the shared noise schedule (agents.md §4.4, §4.8).

The original builds diffusers' ``DDIMScheduler(num_train_timesteps=1000, beta_schedule="scaled_linear",
prediction_type="sample")`` with its defaults (β 1e-4 → 0.02, clip_sample to [-1, 1], set_alpha_to_one,
η = 0): `navsim_lite.agents.perception.diffusion` has those formulas. What is DiffusionDrive's own is
which timesteps it visits and where each DDIM update lands:

- training draws t uniformly from [0, 50) (the truncation); inference noises the anchors at t = 8;
- the denoiser is then evaluated at ``round(i · 20 / steps)`` for i = steps-1 … 0 (`inference_timesteps`);
- each update goes from t to t − 1 whatever timestep is evaluated next, because the original calls
  ``set_timesteps(1000)`` (diffusers' previous timestep is t − 1000 // 1000); the update at t = 0 returns the
  clipped clean prediction.
"""

from __future__ import annotations

import numpy as np
import torch

from navsim_lite.agents.diffusiondrive.config import DiffusionDriveConfig
from navsim_lite.agents.perception.diffusion import DiffusionSchedule, scaled_linear_betas

CLIP_SAMPLE = 1.0  # diffusers' clip_sample_range: normalised trajectories live in [-1, 1]


def diffusiondrive_schedule(config: DiffusionDriveConfig) -> DiffusionSchedule:
    return DiffusionSchedule(
        scaled_linear_betas(config.num_train_timesteps, config.beta_start, config.beta_end)
    )


def inference_timesteps(num_steps: int, span: int) -> list[int]:
    """The timesteps at which the denoiser is evaluated, noisiest first, as DiffusionDrive computes them
    (``step_ratio = 20 / step_num``). With span 20: 1 step → [0], 2 → [10, 0] (the original),
    3 → [13, 7, 0], 5 → [16, 12, 8, 4, 0]."""
    if num_steps < 1:
        raise ValueError(f"num_inference_steps is {num_steps}, expected >= 1")
    return [int(t) for t in np.round(np.arange(num_steps) * (span / num_steps))[::-1]]


def denoising_step(
    schedule: DiffusionSchedule, sample: torch.Tensor, predicted_clean: torch.Tensor, timestep: int
) -> torch.Tensor:
    """The DDIM update (η = 0) of the original from ``timestep`` to ``timestep - 1``."""
    return schedule.ddim_step(sample, predicted_clean, timestep, timestep - 1, clip=CLIP_SAMPLE)
