"""The baseline agents: constant velocity, human replay, ego-status MLP (training and checkpoints)."""

from __future__ import annotations

import numpy as np
import pytest

from navsim_lite.errors import InputError
from navsim_lite.evaluation.sources import SceneDirSource
from navsim_lite.registry import AgentSpec
from tests.fixtures.roads import mapless_log, mapless_logs


def test_constant_velocity_drives_straight_at_the_current_speed():
    log = mapless_log("cv", 8.0)
    agent = AgentSpec("constant_velocity").build()
    (plan,) = agent.compute_trajectory([log.agent_input(log.tokens()[0])])
    np.testing.assert_allclose(plan.poses[:, 0], 4.0 * np.arange(1, 9))
    assert not plan.poses[:, 1:].any()


def test_human_replays_the_logged_future():
    log = mapless_logs()[2]
    token = log.tokens()[3]
    agent = AgentSpec("human").build()
    assert agent.requires_scene
    (plan,) = agent.compute_trajectory([log.agent_input(token)], [log.scene(token)])
    np.testing.assert_allclose(plan.poses, log.scene(token).future_trajectory())
    with pytest.raises(InputError, match="needs the scenes"):
        agent.compute_trajectory([log.agent_input(token)])


def _scene_folder(root):
    """The in-memory fixture logs as .mcap files (training reads features through the feature cache,
    which keys them by log file)."""
    from navsim_lite.io import SceneSet, write_log

    scene_set = SceneSet.create(root)
    for log in mapless_logs():
        scene_set.add_log(log.name, write_log(log, root / f"{log.name}.mcap"))
    scene_set.write_index()
    return root


def _train(scenes, out, spec):
    from navsim_lite.training.loop import TrainingConfig, train

    features = scenes / "features"
    # 50 steps (one batch per epoch): under the protocol's gradient clipping the net needs about 40
    # to plan the fastest log within 5 m
    return train(
        TrainingConfig(spec, SceneDirSource(scenes), out, epochs=50, feature_cache=features, progress=False)
    )


@pytest.fixture(scope="module")
def trained(tmp_path_factory):
    pytest.importorskip("torch")
    scenes = _scene_folder(tmp_path_factory.mktemp("logs"))
    out = tmp_path_factory.mktemp("train")
    spec = AgentSpec("ego_status_mlp", (("hidden_dim", "32"), ("learning_rate", "1e-2")))
    return spec, out, _train(scenes, out, spec), scenes


def test_ego_status_mlp_learns_and_saves_a_weights_only_checkpoint(trained):
    import torch

    spec, out, log, scenes = trained
    losses = [e["train_loss"]["loss"] for e in log["history"]]
    assert losses[-1] < 0.3 * losses[0]
    assert log["train"]["num_tokens"] == 28
    payload = torch.load(out / "checkpoint.pt", weights_only=True)
    # without a val split the checkpoint that ships is the last epoch's
    assert payload["agent"] == "ego_status_mlp" and payload["training"]["epoch"] == 49
    # features and targets were cached per builder, one shard per log
    assert len(list((scenes / "features" / "ego_status_v1-v1").glob("*.npz"))) == 4


def test_ego_status_mlp_checkpoint_reproduces_the_learned_plans(trained):
    spec, out, *_ = trained
    agent = AgentSpec(spec.agent, spec.overrides, out / "checkpoint.pt").build()
    log = mapless_log("fast", 12.5)
    (plan,) = agent.compute_trajectory([log.agent_input(log.tokens()[0])])
    # the fastest training log went 50 m in 4 s; a fresh net would not be near that
    assert plan.poses.shape == (8, 3) and abs(plan.poses[-1, 0] - 50.0) < 5.0


def test_ego_status_mlp_rejects_mismatched_or_missing_weights(trained, tmp_path):
    spec, out, *_ = trained
    with pytest.raises(InputError, match="does not fit agent 'ego_status_mlp'"):
        AgentSpec("ego_status_mlp", (("hidden_dim", "16"),), out / "checkpoint.pt").build()
    with pytest.raises(InputError, match="no such file"):
        AgentSpec("ego_status_mlp", (), tmp_path / "missing.pt").build()
    (tmp_path / "junk.pt").write_bytes(b"not a checkpoint")
    with pytest.raises(InputError, match="cannot be read as a weights-only torch file"):
        AgentSpec("ego_status_mlp", (), tmp_path / "junk.pt").build()


def test_a_checkpoint_of_another_agent_is_refused_naming_both(tmp_path):
    torch = pytest.importorskip("torch")
    torch.set_num_threads(1)
    payload = AgentSpec("ego_status_mlp", (("runtime", "torch"),)).build().checkpoint_payload()
    path = tmp_path / "other.pt"
    torch.save({**payload, "agent": "transfuser"}, path)  # weights of the same layout, another agent's
    with pytest.raises(InputError) as refused:
        AgentSpec("ego_status_mlp", (), path).build()
    assert str(refused.value) == (
        f"--checkpoint {path}: agent: holds the weights of agent 'transfuser', not of 'ego_status_mlp'"
    )


def test_training_is_seeded(trained, tmp_path):
    spec, _, first, scenes = trained
    again = _train(scenes, tmp_path, spec)
    assert [e["train_loss"] for e in again["history"]] == [e["train_loss"] for e in first["history"]]


def test_shipped_checkpoint_is_small_and_drives_forward():
    from navsim_lite.agents.ego_status_mlp.agent import EgoStatusMLPAgent

    shipped = EgoStatusMLPAgent.shipped_checkpoint()

    assert shipped.is_file() and shipped.stat().st_size < 1_000_000
    agent = AgentSpec("ego_status_mlp").build()  # loads the shipped weights by default
    log = mapless_log("cruise", 10.0)
    (plan,) = agent.compute_trajectory([log.agent_input(log.tokens()[0])])
    # trained on the synthetic train split: at 10 m/s going straight it plans roughly 40 m ahead
    assert 25.0 < plan.poses[-1, 0] < 55.0 and abs(plan.poses[-1, 1]) < 5.0
    untrained = AgentSpec("ego_status_mlp", (("use_shipped_checkpoint", "false"),)).build()
    (raw,) = untrained.compute_trajectory([log.agent_input(log.tokens()[0])])
    assert abs(raw.poses[-1, 0]) < 5.0
