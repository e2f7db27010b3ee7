"""Tiny DiffE2E: the shared DDIM schedule, the decoder's token layout, the data statistics, the two
training stages, seeded inference, the ablation switches and checkpoints."""

from __future__ import annotations

import math

import numpy as np
import pytest

torch = pytest.importorskip("torch")

from navsim_lite.agent import Trajectory, torch_generator  # noqa: E402
from navsim_lite.agents.diffe2e.agent import DiffE2EAgent  # noqa: E402
from navsim_lite.agents.diffe2e.config import DiffE2EConfig  # noqa: E402
from navsim_lite.agents.diffe2e.loss import speed_targets  # noqa: E402
from navsim_lite.agents.diffe2e.schedule import build_schedule, sampling_steps  # noqa: E402
from navsim_lite.agents.perception.diffusion import (  # noqa: E402
    DiffusionSchedule,
    scaled_linear_betas,
    squared_cosine_betas,
)
from navsim_lite.training.protocol import TrainingSchedule  # noqa: E402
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


def tiny_config(**overrides) -> DiffE2EConfig:
    fields = dict(
        perception=tiny_perception_config(image_tokens=True),
        decoder_layers=1,
        decoder_heads=2,
        decoder_ffn=32,
        timestep_mlp_ratio=1,
        use_shipped_checkpoint=False,
    )
    return DiffE2EConfig(**{**fields, **overrides})


def fitted_agent(**overrides) -> DiffE2EAgent:
    return fitted(DiffE2EAgent, tiny_config(**overrides))


# --- schedule -------------------------------------------------------------------------------------------
def test_squared_cosine_alpha_bar_at_the_two_inference_steps():
    """ᾱ_t telescopes to f((t + 1) / T) / f(0) with f(s) = cos²((s + 0.008) / 1.008 · π/2); only the
    last beta (uncapped: 1) is capped at 0.999, so ᾱ_99 = f(0.99) / f(0) · 0.001."""
    schedule = build_schedule(DiffE2EConfig())

    def f(s):
        return math.cos((s + 0.008) / 1.008 * math.pi / 2) ** 2

    assert schedule.num_train_steps == 100
    assert schedule.inference_timesteps(2, "trailing") == [99, 49]
    np.testing.assert_allclose(float(schedule.alpha_bar(49)), f(0.5) / f(0.0), rtol=1e-12)
    np.testing.assert_allclose(float(schedule.alpha_bar(99)), f(0.99) / f(0.0) * (1 - 0.999), rtol=1e-12)
    assert float(schedule.alpha_bar(-1)) == 1.0
    assert abs(float(schedule.alpha_bar(49)) - 0.494) < 1e-3  # about half signal at the second step


def test_timestep_spacings_and_step_pairs():
    schedule = DiffusionSchedule(squared_cosine_betas(100))
    assert schedule.inference_timesteps(2, "leading") == [50, 0]
    assert schedule.inference_timesteps(1, "trailing") == [99]
    assert schedule.inference_timesteps(5, "trailing") == [99, 79, 59, 39, 19]
    assert schedule.inference_timesteps(10, "trailing")[-1] == 9
    assert sampling_steps(schedule, DiffE2EConfig()) == [(99, 49), (49, -1)]
    assert sampling_steps(schedule, DiffE2EConfig(timestep_spacing="leading")) == [(50, 0), (0, -1)]


def test_ddim_step_inverts_the_forward_process_and_clips_only_the_clean_estimate():
    schedule = DiffusionSchedule(scaled_linear_betas(1000))
    x0, noise = torch.tensor([[0.3, -0.7]]), torch.tensor([[1.2, 0.4]])
    x_t = schedule.add_noise(x0, noise, 500)
    torch.testing.assert_close(schedule.epsilon_from_x0(x_t, x0, 500), noise)
    torch.testing.assert_close(schedule.x0_from_epsilon(x_t, noise, 500), x0)
    # with the exact clean estimate, DDIM lands on the forward process at t_prev with the same noise
    torch.testing.assert_close(schedule.ddim_step(x_t, x0, 500, 200), schedule.add_noise(x0, noise, 200))
    # to -1: the clean estimate, clipped
    np.testing.assert_allclose(schedule.ddim_step(x_t, 3 * x0, 500, -1, clip=1.0).numpy(), [[0.9, -1.0]])


# --- decoder layout -------------------------------------------------------------------------------------
@pytest.mark.parametrize(
    ("mode", "tokens", "condition"),
    [("hybrid", 10, 83), ("full_diffusion", 8, 83), ("full_supervision", 10, 82)],
)
def test_decoder_token_layout(mode, tokens, condition):
    """8 waypoint tokens + 2 explicit tokens (speed class, speed); the condition is 64 BEV + 1 global +
    16 image + 1 goal (+ 1 timestep with diffusion) tokens."""
    agent = fitted_agent(decoder_mode=mode)
    model = agent.model
    assert model.decoder.num_tokens == tokens
    assert model.condition.position.shape[1] == condition
    features = random_features(2, agent.config.perception)
    scene = model.condition.scene_tokens(model.perception(features), features["status"])
    noisy = torch.zeros(2, 8, 3) if mode != "full_supervision" else None
    assert model.decoder.tokens(noisy, 2).shape == (2, tokens, agent.config.perception.d_model)
    assert model.condition(scene, torch.tensor([99, 49]) if noisy is not None else None).shape[1] == condition
    predictions = infer(agent, features, [0, 1])
    assert predictions["trajectory"].shape == (2, 8, 3)
    assert ("speed_logits" in predictions) == (mode != "full_diffusion")


# --- data statistics ------------------------------------------------------------------------------------
def test_fit_data_statistics_stores_normalisation_and_class_weights():
    train = train_trajectories()
    agent = fitted_agent()
    model = agent.model
    flat = train.reshape(-1, 3)
    np.testing.assert_allclose(model.trajectory_low.numpy(), flat.min(0), rtol=1e-6, atol=1e-7)
    np.testing.assert_allclose(model.trajectory_high.numpy(), flat.max(0), rtol=1e-6, atol=1e-7)
    normalised = model.normalise(torch.as_tensor(train, dtype=torch.float32))
    assert normalised.min() >= -1 - 1e-6 and normalised.max() <= 1 + 1e-6
    torch.testing.assert_close(model.denormalise(normalised), torch.as_tensor(train, dtype=torch.float32))
    # the class reads the speed at +2 s: the poses at 1.5 s and 2.5 s, 1 s apart
    speed = np.linalg.norm(train[:, 4, :2] - train[:, 2, :2], axis=-1) / 1.0
    classes = np.digitize(speed, [0.5, 2.0, 8.0])
    counts = np.bincount(classes, minlength=4) + 1.0
    np.testing.assert_allclose(model.speed_class_weights.numpy(), counts.sum() / (4 * counts), rtol=1e-6)
    state = model.state_dict()
    assert {"trajectory_low", "trajectory_high", "speed_class_weights", "statistics_fitted"} <= set(state)
    assert bool(model.statistics_fitted)


def test_speed_targets_classes_and_mean_speed():
    t = torch.arange(1, 9, dtype=torch.float32) * 0.5
    speeds = torch.tensor([0.0, 1.0, 5.0, 12.0])
    trajectory = torch.stack([speeds[:, None] * t, torch.zeros(4, 8), torch.zeros(4, 8)], dim=-1)
    classes, mean_speed = speed_targets(trajectory, DiffE2EConfig())
    assert classes.tolist() == [0, 1, 2, 3]
    torch.testing.assert_close(mean_speed, speeds)
    # a car braking to a stop by +2 s is "brake" whatever its mean speed
    braking = torch.tensor([[4.0, 7.0, 8.8, 9.0, 9.0, 9.0, 9.0, 9.0]])
    classes, _ = speed_targets(torch.stack([braking, 0 * braking, 0 * braking], dim=-1), DiffE2EConfig())
    assert classes.tolist() == [0]


def test_training_refuses_unfitted_statistics():
    torch.manual_seed(0)
    agent = DiffE2EAgent(tiny_config())
    config = agent.config.perception
    with pytest.raises(RuntimeError, match="fit_data_statistics"):
        agent.forward(random_features(1, config), random_targets(1, config), seeded([0]))


# --- training stages ------------------------------------------------------------------------------------
def _optimizer_step(agent, seed=0):
    config = agent.config.perception
    features, targets = random_features(2, config, seed), random_targets(2, config, seed)
    optimizer, _ = agent.optimizers(TrainingSchedule(epochs=2, steps_per_epoch=1))
    agent.model.train()
    optimizer.zero_grad(set_to_none=True)
    predictions = agent.forward(features, targets, seeded([seed, seed + 1]))
    losses = agent.compute_loss(features, targets, predictions)
    losses["loss"].backward()
    optimizer.step()
    return losses


def _snapshot(module) -> dict[str, torch.Tensor]:
    return {name: p.detach().clone() for name, p in module.named_parameters()}


def _changed(module, before) -> set[str]:
    return {name for name, p in module.named_parameters() if not torch.equal(p, before[name])}


def test_stage_two_freezes_the_trunk_and_trains_the_decoder():
    agent = fitted_agent()
    agent.on_epoch_start(1, 2)
    assert agent.stage == "planning"
    trunk, head = agent.model.perception, torch.nn.ModuleList([agent.model.condition, agent.model.decoder])
    trunk_before, head_before = _snapshot(trunk), _snapshot(head)
    losses = _optimizer_step(agent)
    assert not trunk.training and agent.model.training  # train() keeps the frozen trunk in eval mode
    # the image-token projection, read by this head only, trains with the decoder
    projection = {name for name, _ in trunk.named_parameters() if name.startswith("image_projection.")}
    assert {name for name, p in trunk.named_parameters() if p.requires_grad} == projection
    assert _changed(trunk, trunk_before) == projection
    assert _changed(head, head_before) == set(head_before)
    torch.testing.assert_close(losses["loss"], losses["planning"])  # perception terms reported only
    assert {"agent_class", "agent_box", "bev_semantic", "trajectory", "speed_class", "speed"} <= set(losses)


def test_stage_one_trains_the_trunk_only_and_stages_follow_the_epochs():
    agent = fitted_agent()
    agent.on_epoch_start(0, 2)
    assert agent.stage == "perception" and agent.model.perception.training
    trunk_before, head_before = _snapshot(agent.model.perception), _snapshot(agent.model.decoder)
    losses = _optimizer_step(agent)
    torch.testing.assert_close(losses["loss"], losses["perception"])
    assert _changed(agent.model.decoder, head_before) == set()
    assert _changed(agent.model.perception, trunk_before)
    stages = [agent.on_epoch_start(epoch, 6) or agent.stage for epoch in range(6)]
    assert stages == ["perception"] * 3 + ["planning"] * 3
    agent.on_epoch_start(2, 6)  # a resumed run back in stage 1 unfreezes the trunk
    assert all(p.requires_grad for p in agent.model.perception.parameters())


@pytest.mark.parametrize(("stages", "expected"), [("one_stage", "joint"), ("two_stage_joint", "joint")])
def test_joint_variants_train_everything(stages, expected):
    agent = fitted_agent(training_stages=stages)
    agent.on_epoch_start(1, 2)
    assert agent.stage == expected
    trunk_before = _snapshot(agent.model.perception)
    losses = _optimizer_step(agent)
    torch.testing.assert_close(losses["loss"], losses["planning"] + losses["perception"])
    assert _changed(agent.model.perception, trunk_before)


# --- seeded inference -----------------------------------------------------------------------------------
def test_the_same_seed_gives_the_same_plan_another_seed_another():
    agent = fitted_agent()
    features = random_features(1, agent.config.perception)
    first = infer(agent, features, [7])["trajectory"]
    assert torch.equal(first, infer(agent, features, [7])["trajectory"])
    assert not torch.allclose(first, infer(agent, features, [8])["trajectory"])


def test_a_batch_of_three_plans_as_three_singles():
    agent = fitted_agent(num_samples=2)
    features = random_features(3, agent.config.perception)
    batched = infer(agent, features, [3, 4, 5])
    for i, seed in enumerate([3, 4, 5]):
        alone = infer(agent, {k: v[i : i + 1] for k, v in features.items()}, [seed])
        for key in ("trajectory", "trajectories", "speed_logits"):
            torch.testing.assert_close(alone[key][0], batched[key][i], rtol=1e-5, atol=1e-5, msg=key)


def test_k_samples_the_first_is_the_single_sample_plan():
    agent = fitted_agent()
    features = random_features(2, agent.config.perception)
    single = infer(agent, features, [1, 2])
    assert "trajectories" not in single
    agent.config.num_samples = 3
    multi = infer(agent, features, [1, 2])
    assert multi["trajectories"].shape == (2, 3, 8, 3)
    torch.testing.assert_close(multi["scores"], torch.full((2, 3), 1 / 3))
    torch.testing.assert_close(multi["trajectory"], single["trajectory"], rtol=1e-5, atol=1e-5)
    torch.testing.assert_close(multi["trajectories"][:, 0], multi["trajectory"])
    assert not torch.allclose(multi["trajectories"][:, 1], multi["trajectories"][:, 0])


def test_validation_forward_plans_like_evaluation():
    """In eval mode with targets, the plan is the sampler's (noise drawn first), and the losses exist."""
    agent = fitted_agent()
    config = agent.config.perception
    features, targets = random_features(2, config), random_targets(2, config)
    plain = infer(agent, features, [1, 2])
    with torch.no_grad():
        validation = agent.forward(features, targets, seeded([1, 2]))
    torch.testing.assert_close(validation["trajectory"], plain["trajectory"])
    assert "denoiser_output" in validation
    assert torch.isfinite(agent.compute_loss(features, targets, validation)["loss"])


@pytest.mark.parametrize(
    "overrides",
    [
        dict(prediction_type="epsilon"),
        dict(num_inference_steps=5, timestep_spacing="leading"),
        dict(decoder_mode="full_diffusion"),
        dict(decoder_mode="full_supervision"),
        dict(gru_readout=False),
        dict(reconstruction_norm="l2", clip_sample=None),
    ],
)
def test_ablation_switches_train_and_plan(overrides):
    agent = fitted_agent(**overrides)
    agent.on_epoch_start(1, 2)
    losses = _optimizer_step(agent)
    assert torch.isfinite(losses["loss"]) and losses["trajectory"] > 0
    plan = infer(agent, random_features(1, agent.config.perception), [0])["trajectory"]
    assert plan.shape == (1, 8, 3) and torch.isfinite(plan).all()


def test_epsilon_prediction_targets_the_noise():
    agent = fitted_agent(prediction_type="epsilon")
    config = agent.config.perception
    agent.model.train()
    targets = random_targets(2, config)
    predictions = agent.forward(random_features(2, config), targets, seeded([0, 1]))
    clean = agent.model.normalise(targets["trajectory"])
    assert not torch.allclose(predictions["denoiser_target"], clean)
    generator = torch_generator(0)
    torch.randint(100, (), generator=generator)
    torch.testing.assert_close(predictions["denoiser_target"][0], torch.randn((8, 3), generator=generator))


# --- checkpoints and the plugin API ---------------------------------------------------------------------
def test_checkpoint_round_trip_with_weights_only(tmp_path):
    agent = fitted_agent(gru_readout=False)
    path = tmp_path / "checkpoint.pt"
    torch.save(agent.checkpoint_payload(), path)
    payload = torch.load(path, weights_only=True)
    assert payload["agent"] == "diffe2e" and payload["config"]["gru_readout"] is False
    torch.manual_seed(1)  # other initial weights, unfitted statistics
    restored = DiffE2EAgent(tiny_config(gru_readout=False))
    restored.initialize(path)
    for name in ("trajectory_low", "trajectory_high", "speed_class_weights", "statistics_fitted"):
        assert torch.equal(getattr(restored.model, name), getattr(agent.model, name)), name
    features = random_features(1, agent.config.perception)
    assert torch.equal(
        infer(restored, features, [4])["trajectory"], infer(agent, features, [4])["trajectory"]
    )


def test_compute_trajectory_on_a_generated_log():
    from navsim_lite.sensors import register_log
    from tests.fixtures.roads import mapless_log

    agent = fitted_agent(num_samples=2)
    agent.initialize()
    log = mapless_log("diffe2e", 8.0)
    register_log(log)  # an in-memory log: its sensors are rendered on demand
    tokens = log.tokens()[:2]
    plans = agent.compute_trajectory([log.agent_input(t) for t in tokens], seeds=[1, 2])
    assert len(plans) == 2 and all(isinstance(p, Trajectory) for p in plans)
    assert plans[0].poses.shape == (8, 3) and plans[0].num_modes == 2
    np.testing.assert_allclose(plans[0].modes[0], plans[0].poses)
    again = agent.compute_trajectory([log.agent_input(tokens[0])], seeds=[1])
    np.testing.assert_allclose(again[0].poses, plans[0].poses, rtol=1e-5, atol=1e-5)
