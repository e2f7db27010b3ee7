"""Tiny DiffE2E (Zhao et al., arXiv 2505.19516; agents.md §5, §8.5): the shared TinyFuser perception and a
hybrid decoder in which x0-predicting diffusion tokens (pure Gaussian start, squared-cosine schedule over
100 steps, 2 DDIM steps) and explicit speed tokens attend jointly to the scene, goal and timestep, trained
in two stages. A reimplementation: DiffE2E has no public code, and its config says which choices are ours."""

from navsim_lite.agents.diffe2e.config import DiffE2EConfig

__all__ = ["DiffE2EConfig"]
