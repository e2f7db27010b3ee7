"""The transfuser agent end to end at tiny widths: forward, loss terms, gradients, checkpoints that load
with ``weights_only=True``, and plans from the real feature builders on a small generated log."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
import torch

from navsim_lite.agent import Trajectory, collate
from navsim_lite.agents.transfuser.agent import TransfuserAgent
from navsim_lite.agents.transfuser.config import TransfuserConfig
from navsim_lite.errors import InputError
from navsim_lite.registry import resolve_agent_class
from navsim_lite.sensors import register_log
from tests.fixtures.roads import car, log_on_map, walkway_road_map
from tests.learned.tiny_inputs import random_features, random_targets, tiny_perception_config

torch.set_num_threads(1)

LOSS_TERMS = {"loss", "trajectory", "agent_class", "agent_box", "bev_semantic", "perception"}


def tiny_agent(seed: int = 0, **overrides) -> TransfuserAgent:
    torch.manual_seed(seed)
    config = TransfuserConfig(perception=tiny_perception_config(), trajectory_hidden=16)
    return TransfuserAgent(dataclasses.replace(config, **overrides))


def test_transfuser_is_a_builtin_agent():
    assert resolve_agent_class("transfuser") is TransfuserAgent


def test_forward_loss_and_gradients_to_every_parameter():
    agent = tiny_agent()
    config = agent.config.perception
    features, targets = random_features(3, config), random_targets(3, config)
    predictions = agent.forward(features, targets)
    assert predictions["trajectory"].shape == (3, 8, 3)
    assert predictions["trajectory"][..., 2].abs().max() <= np.pi
    losses = agent.compute_loss(features, targets, predictions)
    assert set(losses) == LOSS_TERMS
    total = losses["trajectory"] + losses["perception"]
    torch.testing.assert_close(losses["loss"].detach(), total)
    losses["loss"].backward()
    without = [n for n, p in agent.model.named_parameters() if p.grad is None or not p.grad.abs().sum() > 0]
    assert without == []


def test_checkpoints_round_trip_with_weights_only(tmp_path):
    trained, fresh = tiny_agent(seed=0), tiny_agent(seed=1)
    path = tmp_path / "checkpoint.pt"
    torch.save(trained.checkpoint_payload(), path)
    payload = torch.load(path, weights_only=True)
    assert payload["agent"] == "transfuser" and payload["config"]["trajectory_hidden"] == 16
    fresh.load_checkpoint(path)
    features = random_features(2, trained.config.perception)
    with torch.no_grad():
        expected, loaded = trained.model.eval()(features), fresh.model.eval()(features)
    for key, value in expected.items():
        torch.testing.assert_close(loaded[key], value, rtol=0, atol=0, msg=key)


def test_the_shipped_checkpoint_loads_unless_switched_off(tmp_path, monkeypatch):
    shipped = tmp_path / "checkpoint.pt"
    torch.save(tiny_agent(seed=0).checkpoint_payload(), shipped)
    monkeypatch.setattr(TransfuserAgent, "shipped_checkpoint", classmethod(lambda cls: shipped))
    reference = tiny_agent(seed=0).model.state_dict()
    for use_shipped, loads in ((True, True), (False, False)):
        agent = tiny_agent(seed=1, use_shipped_checkpoint=use_shipped)
        agent.initialize()
        same = all(torch.equal(v, reference[k]) for k, v in agent.model.state_dict().items())
        assert same is loads


def test_without_any_trained_weights_initialize_refuses(tmp_path, monkeypatch):
    monkeypatch.setattr(TransfuserAgent, "shipped_checkpoint", classmethod(lambda cls: tmp_path / "none.pt"))
    with pytest.raises(InputError, match="no trained weights"):
        tiny_agent().initialize()
    tiny_agent(use_shipped_checkpoint=False).initialize()  # asked for explicitly: random weights


@pytest.fixture(scope="module")
def small_log():
    objects = [car("lead", 18.0, -1.75), car("oncoming", 30.0, 1.75, np.pi)]
    log = log_on_map(
        walkway_road_map(), ego_start=(0.0, -1.75, 0.0), ego_speed=6.0, objects=objects, name="tf-0001"
    )
    register_log(log)
    return log


def test_compute_trajectory_from_the_real_builders(small_log):
    agent = tiny_agent(use_shipped_checkpoint=False)  # a shipped checkpoint has the default widths
    agent.initialize()
    tokens = small_log.tokens()[:2]
    inputs = [small_log.agent_input(token) for token in tokens]
    plans = agent.compute_trajectory(inputs, seeds=[1, 2])
    assert len(plans) == 2 and all(isinstance(p, Trajectory) and p.poses.shape == (8, 3) for p in plans)

    scene = small_log.scene(tokens[0])
    sample = {**agent.compute_features(inputs[0]), **agent.compute_targets(scene)}
    batch = collate([sample])
    losses = agent.compute_loss(batch, batch, agent.forward(batch, batch))
    assert torch.isfinite(losses["loss"]) and batch["agent_valid"].sum() >= 1
