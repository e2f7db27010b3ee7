"""A split's training data in RAM, and the seeded rules that make a run depend only on its seed.

Arrays stay in the dtype the feature cache stores (the camera as uint8: a quarter of float32's memory)
and become float32 tensors one batch at a time. Every random choice is a function of the run seed and a
position (epoch, index in the split), never of a generator carried through the run, so a resumed run
draws exactly what the uninterrupted run would have drawn.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from navsim_lite.errors import InputError

if TYPE_CHECKING:  # pragma: no cover
    import torch

# Streams of `_seed_words`: one per kind of draw, so that no two kinds share random numbers.
_SUBSET, _ORDER, _NOISE = 0, 1, 2


@dataclass(frozen=True, eq=False)
class SplitData:
    """``tokens`` and, per key, the stacked arrays of their features and targets (first axis = token)."""

    tokens: tuple[str, ...]
    features: Mapping[str, np.ndarray]
    targets: Mapping[str, np.ndarray]

    def __len__(self) -> int:
        return len(self.tokens)

    def batch(self, indices: np.ndarray) -> tuple[dict[str, torch.Tensor], dict[str, torch.Tensor]]:
        """Features and targets of the samples at ``indices`` as float32 tensors (batch axis first)."""
        return _float_tensors(self.features, indices), _float_tensors(self.targets, indices)


def _float_tensors(arrays: Mapping[str, np.ndarray], indices: np.ndarray) -> dict[str, torch.Tensor]:
    import torch

    return {
        key: torch.from_numpy(values[indices].astype(np.float32, copy=False))
        for key, values in arrays.items()
    }


def load_split(agent, source, tokens: Sequence[str], cache_dir=None, on_token=None) -> SplitData:
    """The agent's features and targets of ``tokens`` through the feature cache (`feature_cache`):
    whatever it lacks is computed once, in one pass over the tokens, and stored for every later run and
    every agent that shares a builder. ``on_token()`` is called as each token is ready."""
    from navsim_lite.training.feature_cache import FeatureCache

    cache = FeatureCache(cache_dir)
    feature_builders, target_builders = agent.feature_builders(), agent.target_builders()
    cache.build([*feature_builders, *target_builders], source, tokens, on_token=on_token)
    features = cache.load(feature_builders, source, tokens)
    return SplitData(tuple(tokens), features, cache.load(target_builders, source, tokens))


def _seed_words(seed: int, stream: int, *position: int) -> np.random.SeedSequence:
    return np.random.SeedSequence([int(seed), stream, *map(int, position)])


def train_subset(tokens: Sequence[str], fraction: float, seed: int) -> list[str]:
    """``round(fraction * N)`` (at least 1) of the sorted ``tokens``, drawn with the run seed; for one
    seed the subsets are nested (25 % within 50 % within 100 %), so a learning curve only adds data."""
    if not 0.0 < fraction <= 1.0:
        raise InputError(f"--train-fraction {fraction}: expected a fraction in (0, 1]")
    ordered = sorted(tokens)
    if fraction == 1.0:
        return ordered
    count = max(1, round(fraction * len(ordered)))
    chosen = np.random.default_rng(_seed_words(seed, _SUBSET)).permutation(len(ordered))[:count]
    return [ordered[i] for i in sorted(chosen)]


def epoch_order(seed: int, epoch: int, num_samples: int) -> np.ndarray:
    """The order in which epoch ``epoch`` visits the samples: a permutation drawn from (seed, epoch)."""
    return np.random.default_rng(_seed_words(seed, _ORDER, epoch)).permutation(num_samples)


def sample_seed(seed: int, epoch: int, index: int) -> int:
    """The training-noise seed of sample ``index`` (its position in the split) in epoch ``epoch``."""
    return int(_seed_words(seed, _NOISE, epoch, index).generate_state(1, np.uint64)[0] >> np.uint64(1))


def sample_generators(seed: int, epoch: int, indices: Sequence[int]) -> list[torch.Generator]:
    """One generator per sample for the agent's training noise (diffusion timesteps and noise)."""
    from navsim_lite.agent import torch_generator

    return [torch_generator(sample_seed(seed, epoch, index)) for index in indices]
