"""The shared perception trunk: the contract's output shapes, batch independence (GroupNorm), gradients
to every parameter, and the Hungarian detection loss against a brute-force assignment."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest
import torch
import torch.nn.functional as F

from navsim_lite.agents.perception.config import PerceptionConfig
from navsim_lite.agents.perception.decoder import Perception
from navsim_lite.agents.perception.loss import match_agents, perception_losses
from tests.learned.tiny_inputs import random_features, random_targets, tiny_perception_config

torch.set_num_threads(1)


def test_perception_outputs_have_the_contract_shapes():
    config = PerceptionConfig(image_tokens=True)
    torch.manual_seed(0)
    output = Perception(config)(random_features(2, config))
    d = config.d_model
    assert {key: tuple(value.shape) for key, value in output.items()} == {
        "bev_tokens": (2, 64, d),
        "bev_map": (2, d, 8, 8),
        "bev_topdown": (2, 16, 32, 32),
        "image_tokens": (2, 16, d),
        "status_token": (2, 1, d),
        "ego_query": (2, d),
        "agent_queries": (2, 30, d),
        "agent_boxes": (2, 30, 5),
        "agent_logits": (2, 30),
        "bev_semantic_logits": (2, 7, 32, 64),
    }
    boxes = output["agent_boxes"]
    assert boxes[..., :2].abs().max() <= 32 and boxes[..., 2].abs().max() <= math.pi


def test_image_tokens_only_when_asked_for():
    config = tiny_perception_config()
    output = Perception(config)(random_features(1, config))
    assert "image_tokens" not in output


def test_a_sample_gives_the_same_outputs_alone_and_in_a_batch():
    config = tiny_perception_config()
    torch.manual_seed(0)
    model = Perception(config).eval()
    features = random_features(4, config)
    with torch.no_grad():
        batched = model(features)
        alone = model({key: value[2:3] for key, value in features.items()})
    for key, value in alone.items():
        torch.testing.assert_close(value, batched[key][2:3], rtol=1e-5, atol=1e-5, msg=key)


def test_perception_losses_reach_every_parameter():
    config = tiny_perception_config(image_tokens=False)
    torch.manual_seed(0)
    model = Perception(config)
    features, targets = random_features(2, config), random_targets(2, config)
    perception_losses(model(features), targets, config)["perception"].backward()
    without = [name for name, p in model.named_parameters() if p.grad is None or not p.grad.abs().sum() > 0]
    assert without == []


def _perfect_predictions(targets, config, order):
    """Predictions equal to the targets with the agent rows in query order ``order``."""
    boxes = targets["agent_boxes"][:, order]
    logits = torch.where(targets["agent_valid"][:, order].bool(), 30.0, -30.0)
    classes = targets["bev_semantic"].long()
    bev = F.one_hot(classes, config.bev_classes).permute(0, 3, 1, 2).float() * 60.0
    return {"agent_boxes": boxes, "agent_logits": logits, "bev_semantic_logits": bev}


def test_losses_vanish_for_perfect_predictions_in_any_query_order():
    config = PerceptionConfig()
    targets = random_targets(3, config)
    order = torch.from_numpy(np.random.default_rng(1).permutation(config.num_agents))
    losses = perception_losses(_perfect_predictions(targets, config, order), targets, config)
    assert losses["agent_box"] < 1e-5 and losses["agent_class"] < 1e-9 and losses["bev_semantic"] < 1e-9
    total = losses["agent_class"] + losses["agent_box"] + losses["bev_semantic"]
    assert losses["perception"] == pytest.approx(total.item())


def _brute_force(boxes, logits, target_boxes, valid, config):
    """The permutation of least matching cost, by enumeration, and the cost matrix."""
    labels = valid[None, :]
    z = logits[:, None]
    bce = np.logaddexp(0.0, z) - labels * z
    xy = np.abs(boxes[:, None, :2] - target_boxes[None, :, :2]).sum(-1) * labels
    cost = config.agent_class_weight * bce + config.agent_box_weight * xy
    rows = np.arange(len(cost))
    best = min(itertools.permutations(rows), key=lambda perm: cost[rows, list(perm)].sum())
    return np.array(best), cost


def test_matching_and_losses_agree_with_a_brute_force_assignment():
    config = PerceptionConfig(num_agents=5)
    rng = np.random.default_rng(3)
    boxes = torch.tensor(rng.uniform(-10, 10, (3, 5, 5)), dtype=torch.float32)
    logits = torch.tensor(rng.normal(0, 2, (3, 5)), dtype=torch.float32)
    target_boxes = torch.tensor(rng.uniform(-10, 10, (3, 5, 5)), dtype=torch.float32)
    valid = torch.tensor([[1, 1, 1, 0, 0], [0, 0, 0, 0, 0], [1, 1, 1, 1, 1]], dtype=torch.float32)
    assignment = match_agents(boxes, logits, target_boxes, valid.bool(), config).numpy()

    box_sum, class_sum = 0.0, 0.0
    for b in range(3):
        best, cost = _brute_force(
            boxes[b].numpy(), logits[b].numpy(), target_boxes[b].numpy(), valid[b].numpy(), config
        )
        rows = np.arange(5)
        assert cost[rows, assignment[b]].sum() == pytest.approx(cost[rows, best].sum(), rel=1e-6)
        np.testing.assert_array_equal(assignment[b], best)  # random costs: the optimum is unique
        matched_valid = valid[b].numpy()[best]
        box_sum += (np.abs(boxes[b].numpy() - target_boxes[b].numpy()[best]).sum(-1) * matched_valid).sum()
        z = logits[b].numpy()
        class_sum += (np.logaddexp(0.0, z) - matched_valid * z).sum()

    targets = {
        "agent_boxes": target_boxes,
        "agent_valid": valid,
        "bev_semantic": torch.zeros(3, *config.bev_semantic_size),
    }
    predictions = {
        "agent_boxes": boxes,
        "agent_logits": logits,
        "bev_semantic_logits": torch.zeros(3, config.bev_classes, *config.bev_semantic_size),
    }
    losses = perception_losses(predictions, targets, config)
    assert losses["agent_box"].item() == pytest.approx(box_sum / valid.sum().item(), rel=1e-5)
    assert losses["agent_class"].item() == pytest.approx(10 * class_sum / 15, rel=1e-5)
    assert losses["bev_semantic"].item() == pytest.approx(10 * math.log(config.bev_classes), rel=1e-5)
