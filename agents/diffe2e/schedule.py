"""DiffE2E's diffusion settings on top of the shared DDIM module (`navsim_lite.agents.perception.diffusion`):
the squared-cosine schedule over T = 100 steps, the timesteps its sampler visits, and the noise each sample
draws from its own generator.

Drawing from one `torch.Generator` per sample (seeded from the token, or from (seed, epoch, sample) while
training) makes a sample's noise independent of the batch it is in and of the worker that runs it.
"""

from __future__ import annotations

from collections.abc import Sequence

import torch

from navsim_lite.agents.diffe2e.config import DiffE2EConfig
from navsim_lite.agents.perception.diffusion import FINAL_TIMESTEP, DiffusionSchedule, squared_cosine_betas


def build_schedule(config: DiffE2EConfig) -> DiffusionSchedule:
    return DiffusionSchedule(squared_cosine_betas(config.num_train_timesteps, config.max_beta))


def sampling_steps(schedule: DiffusionSchedule, config: DiffE2EConfig) -> list[tuple[int, int]]:
    """``(t, t_prev)`` of each DDIM step, noisiest first; the last step goes to the clean sample (-1)."""
    timesteps = schedule.inference_timesteps(config.num_inference_steps, config.timestep_spacing)
    return list(zip(timesteps, [*timesteps[1:], FINAL_TIMESTEP], strict=True))


def _generators_for(batch_size: int, generators: Sequence[torch.Generator] | None) -> list:
    if generators is None:  # no seeds given: torch's global generator (not reproducible across batches)
        return [None] * batch_size
    if len(generators) != batch_size:
        raise ValueError(f"{len(generators)} generators for a batch of {batch_size}")
    return list(generators)


def draw_start_noise(
    generators: Sequence[torch.Generator] | None, batch_size: int, num_samples: int, shape: tuple[int, ...]
) -> torch.Tensor:
    """``(B, K, *shape)`` standard normal noise, the start of the sampler; sample k of a token is drawn
    k-th from its generator, so the first sample does not depend on K."""
    return torch.stack(
        [
            torch.stack([torch.randn(shape, generator=generator) for _ in range(num_samples)])
            for generator in _generators_for(batch_size, generators)
        ]
    )


def draw_training_noise(
    generators: Sequence[torch.Generator] | None, batch_size: int, num_train_timesteps: int, shape
) -> tuple[torch.Tensor, torch.Tensor]:
    """Per sample a timestep ``t ~ U{0 .. T-1}`` and noise ``(*shape)``: ``(B,)`` long and ``(B, *shape)``."""
    timesteps, noise = [], []
    for generator in _generators_for(batch_size, generators):
        timesteps.append(torch.randint(num_train_timesteps, (), generator=generator))
        noise.append(torch.randn(shape, generator=generator))
    return torch.stack(timesteps), torch.stack(noise)
