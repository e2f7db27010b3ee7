"""Tiny TransFuser (agents.md §3, §8.3): the shared TinyFuser perception and one L1-regressed trajectory
from the ego query, the regression baseline the diffusion planners are compared with."""

from navsim_lite.agents.transfuser.config import TransfuserConfig

__all__ = ["TransfuserConfig"]
