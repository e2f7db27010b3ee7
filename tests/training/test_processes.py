"""Training in other processes: killed with SIGKILL and resumed, and data-parallel under torchrun."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time

import pytest
import torch

from navsim_lite.evaluation.sources import SceneDirSource
from navsim_lite.registry import AgentSpec
from navsim_lite.training.distributed import World, local_share
from navsim_lite.training.loop import TrainingConfig, train
from tests.conftest import REPO_ROOT
from tests.training.helpers import TINY_AGENT

# DDP against one process (measured on the tiny agent: weights within 3e-8, losses within 1e-7
# relative): float32 sums in another order, nothing more.
DDP_WEIGHT_TOLERANCE = 1e-6
DDP_LOSS_TOLERANCE = 1e-6


def _env() -> dict[str, str]:
    return {**os.environ, "PYTHONPATH": str(REPO_ROOT), "OMP_NUM_THREADS": "1"}


def _cli_args(scenes, caches, out, *extra: str) -> list[str]:
    args = ["train", "--agent", TINY_AGENT, "--scenes", str(scenes), "--out", str(out), "--no-progress"]
    return [*args, "--feature-cache", str(caches[0]), "--metric-cache", str(caches[1]), *extra]


def _in_process(scenes, caches, out, overrides=(), **config):
    return train(
        TrainingConfig(
            agent=AgentSpec(TINY_AGENT, tuple(o.split("=") for o in overrides)),
            source=SceneDirSource(scenes, "train"),
            out_dir=out,
            feature_cache=caches[0],
            metric_cache=caches[1],
            progress=False,
            **config,
        )
    )


def _state(path) -> dict[str, torch.Tensor]:
    return torch.load(path, weights_only=True)["state_dict"]


@pytest.mark.slow
def test_a_run_killed_with_sigkill_resumes_bit_identically(training_scenes, caches, tmp_path):
    settings = dict(epochs=2, batch_size=2, val_source=None)
    overrides = ("step_sleep_s=0.3",)  # 5 steps of 0.3 s per epoch: time to kill epoch 2 half-way
    straight = _in_process(training_scenes, caches, tmp_path / "straight", overrides, **settings)
    out = tmp_path / "killed"
    args = _cli_args(
        training_scenes, caches, out, "--epochs", "2", "--batch-size", "2", "--val-split", "none"
    )
    process = subprocess.Popen(
        [sys.executable, "-m", "navsim_lite.cli", *args, "--set", overrides[0]], env=_env(), cwd=REPO_ROOT
    )
    deadline = time.monotonic() + 120
    while not (out / "last.pt").is_file() and process.poll() is None and time.monotonic() < deadline:
        time.sleep(0.05)
    process.send_signal(signal.SIGKILL)
    process.wait()
    assert process.returncode == -signal.SIGKILL, "the run ended before it could be killed"
    assert not (out / "checkpoint.pt").exists()
    resumed = _in_process(training_scenes, caches, out, overrides, resume=True, **settings)
    for name in ("last.pt", "checkpoint.pt"):
        a, b = _state(tmp_path / "straight" / name), _state(out / name)
        assert all(a[k].numpy().tobytes() == b[k].numpy().tobytes() for k in a)
    assert [e["train_loss"] for e in straight["history"]] == [e["train_loss"] for e in resumed["history"]]


@pytest.mark.slow
def test_torchrun_with_two_ranks_trains_the_model_of_one_process(training_scenes, caches, tmp_path):
    # batch 4 over 10 samples: batches of 4, 4, 2, so the ranks also share an uneven last batch
    settings = ["--epochs", "2", "--batch-size", "4", "--val-split", "none"]
    command = [sys.executable, "-m", "torch.distributed.run", "--standalone", "--nproc-per-node", "2"]
    command += ["-m", "navsim_lite.cli", *_cli_args(training_scenes, caches, tmp_path / "ddp", *settings)]
    done = subprocess.run(command, env=_env(), cwd=REPO_ROOT, capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stderr[-3000:]
    assert done.stdout.count("final loss") == 1  # rank 0 alone reports (and writes)
    single = _in_process(training_scenes, caches, tmp_path / "one", epochs=2, batch_size=4, val_source=None)
    import json

    ddp = json.loads((tmp_path / "ddp" / "train.json").read_text())
    assert ddp["world_size"] == 2 and single["world_size"] == 1
    for a, b in zip(ddp["history"], single["history"], strict=True):
        assert a["train_loss"] == pytest.approx(b["train_loss"], rel=DDP_LOSS_TOLERANCE)
    a, b = _state(tmp_path / "ddp" / "checkpoint.pt"), _state(tmp_path / "one" / "checkpoint.pt")
    assert max(float((a[k] - b[k]).abs().max()) for k in a) < DDP_WEIGHT_TOLERANCE


def test_each_rank_takes_its_share_of_the_global_batch_weighted_by_its_size():
    batch = torch.arange(5).numpy()
    shares = [local_share(batch, World(rank, 2)) for rank in range(2)]
    assert [list(s[0]) for s in shares] == [[0, 1, 2], [3, 4]]
    assert [s[1] for s in shares] == [1.2, 0.8] and [s[2] for s in shares] == [3, 2]  # weights average to 1
    lone = torch.arange(1).numpy()
    assert [local_share(lone, World(rank, 2))[1:] for rank in range(2)] == [(2.0, 1), (0.0, 0)]
