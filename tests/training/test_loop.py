"""The training loop: outputs, seeding, resume, the hooks it calls, and its one-line errors."""

from __future__ import annotations

import json

import numpy as np
import pytest
import torch

from navsim_lite.cli import main
from navsim_lite.evaluation.sources import SceneDirSource
from navsim_lite.registry import AgentSpec
from navsim_lite.training import loop
from navsim_lite.training.dataset import epoch_order, sample_generators, train_subset
from navsim_lite.training.loop import TrainingConfig, train
from navsim_lite.training.validation import validation_tokens
from tests.training.helpers import TINY_AGENT, TinyAgent


@pytest.fixture
def run(training_scenes, caches):
    """``run(out, *overrides, **config)``: trains the tiny agent (batch 4, 2 epochs, no validation unless
    ``validate=True``) and returns train.json's content."""

    def run(out, *overrides, validate=False, **config):
        config.setdefault("epochs", 2)
        config.setdefault("batch_size", 4)
        return train(
            TrainingConfig(
                agent=AgentSpec(TINY_AGENT, tuple(o.split("=") for o in overrides)),
                source=SceneDirSource(training_scenes, "train"),
                out_dir=out,
                val_source=SceneDirSource(training_scenes, "val") if validate else None,
                feature_cache=caches[0],
                metric_cache=caches[1],
                progress=False,
                **config,
            )
        )

    return run


def _weights(path) -> dict[str, torch.Tensor]:
    return torch.load(path, weights_only=True)["state_dict"]


def _same_state(a: dict, b: dict) -> bool:
    return a.keys() == b.keys() and all(torch.equal(a[k], b[k]) for k in a)


def test_a_run_writes_checkpoints_a_complete_log_and_the_curves(training_scenes, caches, tmp_path, capsys):
    out = tmp_path / "run"
    args = ["train", "--agent", "ego_status_mlp", "--scenes", str(training_scenes), "--out", str(out)]
    args += ["--feature-cache", str(caches[0]), "--metric-cache", str(caches[1]), "--no-progress"]
    assert main([*args, "--epochs", "2", "--batch-size", "4", "--set", "hidden_dim=16"]) == 0
    assert "10 samples, 2 epochs" in capsys.readouterr().out
    log = json.loads((out / "train.json").read_text())
    assert log["finished"] and log["epochs_done"] == 2 and log["seed"] == 0 and log["batch_size"] == 4
    assert log["agent"] == "ego_status_mlp" and log["agent_config"]["hidden_dim"] == 16
    assert log["train"]["split"] == "train" and log["train"]["num_tokens"] == 10
    assert len(log["train"]["fingerprint"]) == 32 and len(log["code"]["source_digest"]) == 32
    assert log["val"]["split"] == "val" and log["val"]["num_tokens"] == 5  # the whole (tiny) val split
    assert log["num_parameters"] == sum(
        p.numel()
        for p in AgentSpec("ego_status_mlp", (("hidden_dim", "16"),))
        .build(initialize=False)
        .model.parameters()
    )
    assert log["protocol"]["learning_rate"] == 1e-3 and log["protocol"]["gradient_clip_norm"] == 1.0
    first, second = log["history"]
    assert second["train_loss"]["loss"] < first["train_loss"]["loss"]
    for record in log["history"]:
        assert set(record["train_loss"]) == {"loss", "l1"}
        assert 0.0 <= record["val"]["pdms"] <= 1.0 and record["val"]["l2_m"] > 0
        assert set(record["val"]["loss"]) == {"loss", "l1"}
        assert record["samples_per_s"] > 0 and record["train_s"] > 0 and record["lr_end"] == 1e-3
    assert log["best"]["epoch"] in (0, 1) and log["files"]["checkpoint"] == str(out / "checkpoint.pt")
    assert (out / "train.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    # every file loads weights-only; what ships is best.pt
    last = torch.load(out / "last.pt", weights_only=True)
    assert last["training"]["epoch"] == 1 and "optimizer" in last["training"]
    assert (out / "checkpoint.pt").read_bytes() == (out / "best.pt").read_bytes()
    shipped = torch.load(out / "checkpoint.pt", weights_only=True)
    assert "optimizer" not in shipped["training"] and shipped["training"]["epoch"] == log["best"]["epoch"]
    agent = AgentSpec("ego_status_mlp", (("hidden_dim", "16"),), out / "checkpoint.pt").build()
    assert _same_state(agent.model.state_dict(), shipped["state_dict"])


def test_one_seed_gives_one_checkpoint_and_another_seed_another(run, tmp_path):
    run(tmp_path / "a", seed=3)
    run(tmp_path / "b", seed=3)
    run(tmp_path / "c", seed=4)
    a, b, c = (torch.load(tmp_path / x / "last.pt", weights_only=True) for x in "abc")
    assert _same_state(a["state_dict"], b["state_dict"])
    assert a["training"]["history"][-1]["train_loss"] == b["training"]["history"][-1]["train_loss"]
    assert not _same_state(a["state_dict"], c["state_dict"])


def test_resuming_an_interrupted_run_is_bit_identical(run, tmp_path, monkeypatch):
    straight = run(tmp_path / "straight", "freeze_from_epoch=1", epochs=3, validate=True)
    original_save_last = loop._Run._save_last

    def killed_after_epoch_one(self, epoch, *args):
        original_save_last(self, epoch, *args)
        if epoch == 0:
            raise KeyboardInterrupt  # as a kill right after last.pt was written

    monkeypatch.setattr(loop._Run, "_save_last", killed_after_epoch_one)
    with pytest.raises(KeyboardInterrupt):
        run(tmp_path / "resumed", "freeze_from_epoch=1", epochs=3, validate=True)
    monkeypatch.undo()
    after_one = _weights(tmp_path / "resumed" / "last.pt")
    fitted = len(TinyAgent.fitted)
    resumed = run(tmp_path / "resumed", "freeze_from_epoch=1", epochs=3, validate=True, resume=True)
    assert len(TinyAgent.fitted) == fitted  # statistics come from last.pt, not fitted again
    for name in ("last.pt", "best.pt", "checkpoint.pt"):
        assert _same_state(_weights(tmp_path / "straight" / name), _weights(tmp_path / "resumed" / name))
    a, b = (
        torch.load(tmp_path / x / "last.pt", weights_only=True)["training"] for x in ("straight", "resumed")
    )
    assert _same_state(a["optimizer"]["state"][0], b["optimizer"]["state"][0])
    assert a["scheduler"] == b["scheduler"]
    for x, y in zip(straight["history"], resumed["history"], strict=True):
        assert x["train_loss"] == y["train_loss"] and x["val"] == y["val"] and x["lr_end"] == y["lr_end"]
    # the first layer, frozen from epoch 1 on, kept its epoch-0 weights (no weight decay either)
    final = _weights(tmp_path / "resumed" / "last.pt")
    assert torch.equal(final["0.weight"], after_one["0.weight"]) and torch.equal(
        final["0.bias"], after_one["0.bias"]
    )
    assert not torch.equal(final["2.weight"], after_one["2.weight"])


def test_statistics_are_fitted_on_the_train_split_before_the_first_epoch(
    run, tmp_path, training_scenes, caches
):
    from navsim_lite.training.dataset import load_split

    source = SceneDirSource(training_scenes, "train")
    data = load_split(TinyAgent(), source, source.tokens(), caches[0])
    fitted = len(TinyAgent.fitted)
    run(tmp_path / "run", epochs=1)
    assert TinyAgent.fitted[fitted:] == [10]
    buffer = _weights(tmp_path / "run" / "checkpoint.pt")["mean_trajectory"]
    np.testing.assert_allclose(buffer.numpy(), data.targets["trajectory"].mean(axis=0), rtol=1e-6)


def test_the_train_fraction_is_a_seeded_nested_subset(run, tmp_path):
    tokens = [f"log-{i}.{t:04d}" for i in range(4) for t in range(25)]
    quarter, half = train_subset(tokens, 0.25, seed=1), train_subset(tokens, 0.5, seed=1)
    assert len(quarter) == 25 and len(half) == 50 and set(quarter) <= set(half)
    assert train_subset(tokens, 0.5, seed=1) == half != train_subset(tokens, 0.5, seed=2)
    assert train_subset(tokens, 1.0, seed=1) == sorted(tokens)
    log = run(tmp_path / "half", train_fraction=0.5, epochs=1)
    assert log["train"]["num_tokens"] == 5 and log["train_fraction"] == 0.5


def test_data_order_and_training_noise_depend_only_on_seed_epoch_and_sample():
    assert sorted(epoch_order(0, 1, 10)) == list(range(10))
    assert list(epoch_order(0, 1, 10)) == list(epoch_order(0, 1, 10)) != list(epoch_order(0, 2, 10))
    draws = [torch.randn(3, generator=g) for g in sample_generators(0, 1, [4, 5, 4])]
    assert torch.equal(draws[0], draws[2]) and not torch.equal(draws[0], draws[1])
    assert not torch.equal(draws[0], torch.randn(3, generator=sample_generators(0, 2, [4])[0]))


def test_the_val_subset_is_fixed_and_nested():
    tokens = [f"log-{i}.{t:04d}" for i in range(10) for t in range(30)]
    small, large = validation_tokens(tokens, 16), validation_tokens(tokens, 64)
    assert len(small) == 16 and set(small) <= set(large) and small == sorted(small)
    assert validation_tokens(list(reversed(tokens)), 16) == small
    assert validation_tokens(tokens, 0) == validation_tokens(tokens, 1000) == sorted(tokens)


def _fails(capsys, args, message):
    assert main(args) == 1
    err = capsys.readouterr().err.strip()
    assert err.startswith("error: ") and "\n" not in err and message in err, err


def test_bad_input_is_one_line(training_scenes, caches, tmp_path, capsys, run):
    base = ["train", "--agent", TINY_AGENT, "--scenes", str(training_scenes), "--no-progress"]
    base += ["--feature-cache", str(caches[0]), "--val-split", "none"]
    _fails(capsys, [*base, "--out", str(tmp_path / "x"), "--epochs", "0"], "--epochs 0: expected >= 1")
    _fails(capsys, [*base, "--out", str(tmp_path / "x"), "--split", "nope"], "--split 'nope'")
    _fails(capsys, [*base[:-2], "--out", str(tmp_path / "x"), "--val-split", "nope"], "--split 'nope'")
    _fails(capsys, [*base, "--out", str(tmp_path / "x"), "--train-fraction", "0"], "--train-fraction 0.0")
    _fails(capsys, [*base, "--agent", "constant_velocity", "--out", str(tmp_path / "x")], "no model to train")
    assert not (tmp_path / "x").exists()
    run(tmp_path / "done", epochs=1)
    _fails(capsys, [*base, "--out", str(tmp_path / "done")], "pass --resume to continue it")
    _fails(
        capsys,
        [*base, "--out", str(tmp_path / "done"), "--epochs", "1", "--resume", "--seed", "1"],
        "--resume " + str(tmp_path / "done") + ": seed differs from the interrupted run (0 there, 1 now)",
    )
    _fails(
        capsys,
        [
            *base,
            "--out",
            str(tmp_path / "done"),
            "--epochs",
            "1",
            "--resume",
            "--batch-size",
            "4",
            "--set",
            "hidden_dim=8",
        ],
        "agent_config differs",
    )
    _fails(capsys, [*base, "--resume"], "--resume: name the run folder to continue with --out")
