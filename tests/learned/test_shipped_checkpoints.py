"""The checkpoints shipped beside the learned agents: weights-only files that the default agent loads and
plans with, on a fresh machine, without training."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from navsim_lite.agent import Trajectory
from navsim_lite.registry import resolve_agent_class

torch.set_num_threads(1)

SHIPPED = ("transfuser", "diffusiondrive", "diffe2e")


@pytest.mark.parametrize("name", SHIPPED)
def test_the_shipped_checkpoint_is_weights_only_and_plans(name, shipped_road_log):
    cls = resolve_agent_class(name)
    path = cls.shipped_checkpoint()
    assert path.is_file(), f"{name}: no checkpoint shipped at {path}"
    assert path.stat().st_size <= 10 * 2**20
    payload = torch.load(path, map_location="cpu", weights_only=True)
    assert payload["agent"] == name and payload["state_dict"]

    agent = cls(cls.config_class(runtime="torch"))
    agent.initialize()  # the shipped weights on torch (eval runs their ONNX export: tests/inference)
    for key, value in payload["state_dict"].items():
        assert torch.equal(agent.model.state_dict()[key], value), key
    tokens = shipped_road_log.tokens()[:2]
    plans = agent.compute_trajectory([shipped_road_log.agent_input(t) for t in tokens], seeds=[3, 4])
    assert all(isinstance(p, Trajectory) and p.poses.shape == (8, 3) for p in plans)
    # a trained planner drives forward along the road at a speed of the order of the ego's 8 m/s
    final_x = np.array([p.poses[-1, 0] for p in plans])
    assert ((final_x > 5.0) & (final_x < 80.0)).all(), final_x
