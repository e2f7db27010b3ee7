"""Tiny DiffusionDrive (agents.md §4, §8.4): the shared TinyFuser perception and a truncated-diffusion
planning head, 20 train-split k-means anchors denoised in 2 DDIM steps by a 2-layer scoring cascade."""

from navsim_lite.agents.diffusiondrive.config import DiffusionDriveConfig

__all__ = ["DiffusionDriveConfig"]
