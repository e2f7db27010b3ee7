"""Tiny DiffusionDrive: anchors and normalisation from the train split, the truncated schedule, the
cascade, the loss, seeded inference and checkpoints."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

torch = pytest.importorskip("torch")

from navsim_lite.agents.diffusiondrive.agent import DiffusionDriveAgent  # noqa: E402
from navsim_lite.agents.diffusiondrive.config import DiffusionDriveConfig  # noqa: E402
from navsim_lite.agents.diffusiondrive.loss import positive_modes, trajectory_losses  # noqa: E402
from navsim_lite.agents.diffusiondrive.model import kmeans  # noqa: E402
from navsim_lite.agents.diffusiondrive.schedule import (  # noqa: E402
    denoising_step,
    diffusiondrive_schedule,
    inference_timesteps,
)
from navsim_lite.errors import InputError  # noqa: E402
from tests.learned.tiny_inputs import (  # noqa: E402
    fitted,
    infer,
    random_features,
    random_targets,
    seeded,
    tiny_perception_config,
    train_trajectories,
)

torch.set_num_threads(1)


def tiny_config(**overrides) -> DiffusionDriveConfig:
    fields = dict(
        perception=tiny_perception_config(),
        num_heads=2,
        ffn_dim=32,
        sine_dim_per_coordinate=4,
        kmeans_restarts=3,
        use_shipped_checkpoint=False,
    )
    return DiffusionDriveConfig(**{**fields, **overrides})


def fitted_agent(**overrides) -> DiffusionDriveAgent:
    return fitted(DiffusionDriveAgent, tiny_config(**overrides))


# --- data statistics ------------------------------------------------------------------------------------
def test_kmeans_finds_the_optimal_partition_of_a_toy_set():
    rng = np.random.default_rng(3)
    points = np.concatenate([rng.normal(c, 1.0, (n, 4)) for c, n in ((0.0, 3), (2.5, 2), (6.0, 2))])
    k = 3
    best = min(
        (
            assignment
            for assignment in itertools.product(range(k), repeat=len(points))
            if len(set(assignment)) == k
        ),
        key=lambda a: sum(
            ((points[np.array(a) == c] - points[np.array(a) == c].mean(0)) ** 2).sum() for c in range(k)
        ),
    )
    expected = np.array([points[np.array(best) == c].mean(0) for c in range(k)])
    centres = kmeans(points, k, restarts=5, iterations=100, seed=0)
    np.testing.assert_allclose(centres[np.lexsort(centres.T[::-1])], expected[np.lexsort(expected.T[::-1])])


def test_anchors_and_ranges_come_from_the_train_trajectories_only_and_deterministically():
    train = train_trajectories()
    agent = fitted_agent()
    head = agent.model.head
    anchors = head.anchors.clone()
    assert anchors.shape == (20, 8, 2) and bool(head.statistics_fitted)
    expected = kmeans(train[..., :2].reshape(len(train), -1), 20, 3, 300, 0).reshape(20, 8, 2)
    np.testing.assert_allclose(anchors.numpy(), expected, rtol=1e-6, atol=1e-5)
    np.testing.assert_allclose(head.trajectory_min.numpy(), train[..., :2].reshape(-1, 2).min(0), rtol=1e-6)
    np.testing.assert_allclose(head.trajectory_max.numpy(), train[..., :2].reshape(-1, 2).max(0), rtol=1e-6)
    # planning and training on other ("test") data leaves them alone; refitting the same train split
    # gives the same anchors whatever else was seen
    config = agent.config.perception
    features, targets = random_features(2, config, seed=5), random_targets(2, config, seed=5)
    infer(agent, features, [0, 1])
    agent.model.train()
    agent.forward(features, targets, seeded([0, 1]))
    assert torch.equal(head.anchors, anchors)
    agent.fit_data_statistics(train)
    assert torch.equal(head.anchors, anchors)
    assert torch.equal(fitted_agent().model.head.anchors, anchors)


# --- schedule -------------------------------------------------------------------------------------------
def test_truncated_schedule_noise_level_at_t8_is_the_scaled_linear_one():
    betas = np.linspace(1e-4**0.5, 0.02**0.5, 1000) ** 2
    alpha_bar_8 = np.prod(1 - betas[:9])
    schedule = diffusiondrive_schedule(DiffusionDriveConfig())
    noised = schedule.add_noise(torch.zeros(1, 4), torch.ones(1, 4), 8)
    np.testing.assert_allclose(noised.numpy(), np.sqrt(1 - alpha_bar_8), rtol=1e-6)
    assert abs(np.sqrt(1 - alpha_bar_8) - 0.0318) < 1e-3  # agents.md §4.8: ≈ 0.032 normalised
    # the update at t = 0 returns the clipped clean prediction
    clean = torch.tensor([[0.5, -2.0]])
    np.testing.assert_allclose(denoising_step(schedule, torch.zeros(1, 2), clean, 0).numpy(), [[0.5, -1.0]])


def test_inference_timesteps_per_number_of_steps():
    assert inference_timesteps(2, 20) == [10, 0]  # the original
    assert inference_timesteps(1, 20) == [0]
    assert inference_timesteps(3, 20) == [13, 7, 0]
    assert inference_timesteps(5, 20) == [16, 12, 8, 4, 0]


def test_inference_noises_the_anchors_at_t8_and_evaluates_at_10_and_0():
    agent = fitted_agent()
    head = agent.model.head
    noised, evaluated = [], []
    add_noise, decode = head.schedule.add_noise, head.decode
    head.schedule.add_noise = lambda x0, noise, t: noised.append(t) or add_noise(x0, noise, t)
    head.decode = lambda xy, t, *rest: evaluated.append(t.tolist()) or decode(xy, t, *rest)
    infer(agent, random_features(2, agent.config.perception), [0, 1])
    assert noised == [8] and evaluated == [[10, 10], [0, 0]]


# --- loss and cascade -----------------------------------------------------------------------------------
def test_positive_mode_is_the_nearest_anchor():
    rng = np.random.default_rng(1)
    anchors, trajectory = rng.normal(size=(5, 8, 2)), rng.normal(size=(7, 8, 3))
    expected = [
        np.argmin([np.linalg.norm(t[:, :2] - a, axis=-1).mean() for a in anchors]) for t in trajectory
    ]
    assert positive_modes(torch.tensor(trajectory), torch.tensor(anchors)).tolist() == expected


def test_cascade_layer_2_refines_detached_waypoints():
    agent = fitted_agent()
    config = agent.config.perception
    features, targets = random_features(2, config), random_targets(2, config)
    agent.model.train()
    predictions = agent.forward(features, targets, seeded([0, 1]))
    layer_2_only = trajectory_losses(
        predictions["cascade_trajectories"][:, 1:],
        predictions["cascade_score_logits"][:, 1:],
        targets["trajectory"],
        agent.model.head.anchors,
        agent.config,
    )
    layer_2_only["trajectory"].backward()
    first, second = agent.model.head.layers
    # layer 1 reaches layer 2 only through its waypoints (both start from the same initial queries)
    assert all(p.grad is None or not p.grad.any() for p in first.parameters())
    assert all(p.grad is not None and p.grad.any() for p in second.offset_head.parameters())


def test_forward_backward_and_loss_terms():
    agent = fitted_agent()
    config = agent.config.perception
    features, targets = random_features(3, config), random_targets(3, config)
    agent.model.train()
    predictions = agent.forward(features, targets, seeded([0, 1, 2]))
    assert predictions["trajectory"].shape == (3, 8, 3)
    assert predictions["trajectories"].shape == (3, 20, 8, 3) and predictions["scores"].shape == (3, 20)
    assert predictions["cascade_trajectories"].shape == (3, 2, 20, 8, 3)
    assert predictions["cascade_score_logits"].shape == (3, 2, 20)
    losses = agent.compute_loss(features, targets, predictions)
    assert set(losses) == {
        "loss", "trajectory", "perception", "agent_class", "agent_box", "bev_semantic",
        "score_layer0", "regression_layer0", "score_layer1", "regression_layer1",
    }  # fmt: skip
    weighted = 12 * sum(10 * losses[f"score_layer{i}"] + 8 * losses[f"regression_layer{i}"] for i in range(2))
    torch.testing.assert_close(losses["trajectory"], weighted)
    torch.testing.assert_close(losses["loss"].detach(), losses["trajectory"] + losses["perception"])
    losses["loss"].backward()
    unused = [n for n, p in agent.model.named_parameters() if p.grad is None]
    assert not unused  # DistributedDataParallel needs every parameter in the graph


def test_loss_refuses_unfitted_anchors():
    agent = DiffusionDriveAgent(tiny_config())
    config = agent.config.perception
    features, targets = random_features(1, config), random_targets(1, config)
    predictions = agent.forward(features, targets, seeded([0]))
    with pytest.raises(InputError, match="fit_data_statistics"):
        agent.compute_loss(features, targets, predictions)


# --- inference --------------------------------------------------------------------------------------------
def test_inference_is_seeded_per_sample_whatever_the_batch():
    agent = fitted_agent()
    features = random_features(3, agent.config.perception)
    batched = infer(agent, features, [11, 12, 13])
    again = infer(agent, features, [11, 12, 13])
    for key in ("trajectory", "trajectories", "scores"):
        assert torch.equal(batched[key], again[key])
    other = infer(agent, features, [21, 22, 23])
    assert not torch.equal(batched["trajectories"], other["trajectories"])
    for i, seed in enumerate([11, 12, 13]):
        single = infer(agent, {k: v[i : i + 1] for k, v in features.items()}, [seed])
        for key in ("trajectory", "trajectories", "scores"):  # batched matrix products round differently
            torch.testing.assert_close(single[key][0], batched[key][i], rtol=1e-5, atol=1e-5)


@pytest.mark.parametrize(
    "overrides",
    [
        dict(num_anchors=10),
        dict(bev_grid_sampling=False),
        dict(num_inference_steps=1),
        dict(num_inference_steps=5),
    ],
)
def test_ablation_switches(overrides):
    agent = fitted_agent(**overrides)
    config = agent.config.perception
    features, targets = random_features(2, config), random_targets(2, config)
    modes = agent.config.num_anchors
    assert infer(agent, features, [0, 1])["trajectories"].shape == (2, modes, 8, 3)
    agent.model.train()
    losses = agent.compute_loss(features, targets, agent.forward(features, targets, seeded([0, 1])))
    losses["loss"].backward()
    assert all(p.grad is not None for p in agent.model.parameters())
    if not agent.config.bev_grid_sampling:
        assert agent.model.head.bev_projection is None


# --- checkpoints and the plugin API ---------------------------------------------------------------------
def test_checkpoint_round_trip_restores_anchors_and_ranges(tmp_path):
    agent = fitted_agent()
    path = tmp_path / "checkpoint.pt"
    torch.save(agent.checkpoint_payload(), path)
    restored = DiffusionDriveAgent(tiny_config())
    restored.initialize(path)  # torch.load(weights_only=True)
    for name in ("anchors", "trajectory_min", "trajectory_max", "statistics_fitted"):
        assert torch.equal(getattr(restored.model.head, name), getattr(agent.model.head, name))
    features = random_features(1, agent.config.perception)
    assert torch.equal(
        infer(restored, features, [4])["trajectories"], infer(agent, features, [4])["trajectories"]
    )


def test_a_checkpoint_of_another_configuration_is_refused_with_the_options_that_fit_it(tmp_path):
    agent = fitted_agent(num_anchors=10, bev_grid_sampling=False)
    path = tmp_path / "checkpoint.pt"
    torch.save(agent.checkpoint_payload(), path)
    with pytest.raises(InputError, match="trained with --set num_anchors=10 --set bev_grid_sampling=false"):
        DiffusionDriveAgent(tiny_config()).initialize(path)
    DiffusionDriveAgent(tiny_config(num_anchors=10, bev_grid_sampling=False)).initialize(path)


def test_compute_trajectory_on_a_generated_log_returns_20_scored_modes():
    from navsim_lite.sensors import register_log
    from tests.fixtures.roads import mapless_log

    agent = fitted_agent()
    log = mapless_log("dd", 8.0)
    register_log(log)  # an in-memory log: its sensors are rendered on demand
    tokens = log.tokens()[:2]
    plans = agent.compute_trajectory([log.agent_input(t) for t in tokens], seeds=[1, 2])
    for plan in plans:
        assert plan.poses.shape == (8, 3) and plan.num_modes == 20 and plan.mode_scores.shape == (20,)
        np.testing.assert_array_equal(plan.poses, plan.modes[np.argmax(plan.mode_scores)])
        assert ((plan.mode_scores > 0) & (plan.mode_scores < 1)).all()
