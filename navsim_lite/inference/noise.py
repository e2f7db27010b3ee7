"""Standard normal draws equal to torch's, without torch: what lets the shipped diffusion agents run on
ONNX Runtime with the noise their published scores were computed with.

In eval every token draws its diffusion noise from ``torch.Generator().manual_seed(token_seed)``
(`navsim_lite.agent.torch_generator`). `TorchNormalStream` reproduces the values of successive
``torch.randn(shape, generator=g)`` calls on such a generator: torch's CPU generator is a 32-bit
Mersenne Twister seeded with the low 32 bits of the seed (the reference ``init_genrand``); a float
uniform takes the low 24 bits of one 32-bit output; a float32 normal tensor of n ≥ 16 values fills n
uniforms, turns each block of 16 into normals by Box–Muller (``u1 = 1 - u[j]``, ``u2 = u[j + 8]`` gives
values j and j + 8), and when 16 does not divide n draws 16 fresh uniforms for the last 16 values. The
values agree with torch to float32 rounding (torch evaluates log/sin/cos with its own vector maths):
``tests/inference/test_noise.py`` checks every shape the agents draw against torch itself.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

_STATE_WORDS = 624
_BLOCK = 16


def _mersenne_twister(seed: int) -> np.random.MT19937:
    """A Mersenne Twister in the state ``init_genrand(seed mod 2**32)`` leaves it (torch's seeding)."""
    key = np.empty(_STATE_WORDS, dtype=np.uint32)
    word = int(seed) & 0xFFFFFFFF
    key[0] = word
    for index in range(1, _STATE_WORDS):
        word = (1812433253 * (word ^ (word >> 30)) + index) & 0xFFFFFFFF
        key[index] = word
    generator = np.random.MT19937()
    generator.state = {"bit_generator": "MT19937", "state": {"key": key, "pos": _STATE_WORDS}}
    return generator


class TorchNormalStream:
    """Successive ``torch.randn(shape, generator=torch.Generator().manual_seed(seed))`` draws as float32
    numpy arrays. Shapes of fewer than 16 values take another path in torch and are refused."""

    def __init__(self, seed: int):
        self._twister = _mersenne_twister(seed)

    def _uniforms(self, count: int) -> np.ndarray:
        bits = self._twister.random_raw(count) & 0xFFFFFF
        return bits.astype(np.float32) / np.float32(1 << 24)

    def standard_normal(self, shape: tuple[int, ...]) -> np.ndarray:
        size = int(np.prod(shape))
        if size < _BLOCK:
            raise ValueError(
                f"TorchNormalStream draws tensors of at least {_BLOCK} values, not shape {shape}"
            )
        values = self._uniforms(size)
        for start in range(0, size - _BLOCK + 1, _BLOCK):
            values[start : start + _BLOCK] = _box_muller(values[start : start + _BLOCK])
        if size % _BLOCK:
            values[size - _BLOCK :] = _box_muller(self._uniforms(_BLOCK))
        return values.reshape(shape)


def token_start_noise(draws: tuple[int, tuple[int, ...]] | None, seeds: Sequence[int]) -> np.ndarray | None:
    """A diffusion agent's start noise ``(B, count, *shape)`` float32 for ``draws = (count, shape)``: per
    token ``count`` successive draws from its seed's stream, as the torch agent draws them from
    ``torch.Generator().manual_seed(seed)``; None for ``draws`` None (a deterministic agent)."""
    if draws is None:
        return None
    count, shape = draws
    streams = [TorchNormalStream(seed) for seed in seeds]
    return np.stack([np.stack([stream.standard_normal(shape) for _ in range(count)]) for stream in streams])


def _box_muller(uniforms: np.ndarray) -> np.ndarray:
    half = _BLOCK // 2
    radius = np.sqrt(np.float32(-2.0) * np.log(np.float32(1.0) - uniforms[:half]))
    theta = np.float32(2.0 * np.pi) * uniforms[half:]
    return np.concatenate([radius * np.cos(theta), radius * np.sin(theta)]).astype(np.float32)


__all__ = ["TorchNormalStream", "token_start_noise"]
