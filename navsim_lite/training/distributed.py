"""Data-parallel training on CPU: ``torchrun --nproc-per-node N -m navsim_lite.cli train ...``.

Every rank walks the same data order and takes its share of each global batch (the batch is the
protocol's 32 whatever the number of ranks); DistributedDataParallel over gloo averages the gradients.
Each rank's loss is weighted by its share of the batch, so the averaged gradient is the gradient of the
global batch's mean loss, as in one process, also when the last batch does not divide evenly. Losses that
are not means over samples (the Hungarian detection loss normalises by the boxes of the local batch) make
DDP and one process agree only approximately.
"""

from __future__ import annotations

import os
from collections.abc import Mapping
from dataclasses import dataclass
from datetime import timedelta
from typing import Any

import numpy as np

# Rank 0 computes missing features before the other ranks read them, and validates while they wait at
# the next all-reduce: both can take much longer than gloo's default 30 minutes.
COLLECTIVE_TIMEOUT = timedelta(hours=12)


@dataclass(frozen=True)
class World:
    rank: int = 0
    size: int = 1

    @property
    def is_main(self) -> bool:
        """Rank 0: the one that validates, writes files and shows progress."""
        return self.rank == 0


def join_world() -> World:
    """The process group torchrun describes in the environment (WORLD_SIZE, RANK, MASTER_ADDR...), or a
    single process when it is not set."""
    if int(os.environ.get("WORLD_SIZE", "1")) <= 1:
        return World()
    import torch.distributed as dist

    if not dist.is_initialized():
        dist.init_process_group("gloo", timeout=COLLECTIVE_TIMEOUT)
    return World(dist.get_rank(), dist.get_world_size())


def leave_world(world: World) -> None:
    if world.size > 1:
        import torch.distributed as dist

        dist.destroy_process_group()


def barrier(world: World) -> None:
    if world.size > 1:
        import torch.distributed as dist

        dist.barrier()


def sum_across(world: World, values: Mapping[str, float]) -> dict[str, float]:
    """Each key's sum over the ranks (every rank must pass the same keys)."""
    if world.size == 1:
        return dict(values)
    import torch
    import torch.distributed as dist

    keys = list(values)  # the same order on every rank: the same agent code made them
    totals = torch.tensor([values[key] for key in keys], dtype=torch.float64)
    dist.all_reduce(totals)
    return dict(zip(keys, totals.tolist(), strict=True))


def local_share(batch: np.ndarray, world: World) -> tuple[np.ndarray, float, int]:
    """This rank's samples of the global ``batch``, the weight of its loss, and how many samples count.

    With fewer samples than ranks a rank gets none: it then runs the batch's first sample at weight 0,
    because DDP needs every rank in every gradient all-reduce."""
    local = np.array_split(batch, world.size)[world.rank]
    if len(local) == 0:
        return batch[:1], 0.0, 0
    return local, len(local) * world.size / len(batch), len(local)


def training_step_module(agent, world: World):
    """A module whose call is the agent's forward and loss: wrapped in DDP on several ranks (DDP only
    synchronises gradients of the forward passes it runs itself)."""
    from torch import nn

    class AgentStep(nn.Module):
        def __init__(self):
            super().__init__()
            self.model = agent.model  # registers the parameters for DDP

        def forward(self, features, targets, generators) -> dict[str, Any]:
            predictions = agent.forward(features, targets, generators)
            return agent.compute_loss(features, targets, predictions)

    step = AgentStep()
    if world.size == 1:
        return step
    from torch.nn.parallel import DistributedDataParallel

    # Some agents leave parameters out of the loss for whole stages (DiffE2E trains perception alone
    # first, then freezes it): DDP must look for them each step, and leaves their gradients None.
    return DistributedDataParallel(step, find_unused_parameters=True)
