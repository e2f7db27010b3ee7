"""``navsim-lite train`` then ``navsim-lite eval --checkpoint`` on .mcap logs."""

from __future__ import annotations

import json

from navsim_lite.cli import main


def test_train_then_evaluate_the_checkpoint(scene_dir, tmp_path, capsys):
    out = tmp_path / "train"
    args = ["train", "--agent", "ego_status_mlp", "--scenes", str(scene_dir), "--out", str(out)]
    args += ["--feature-cache", str(tmp_path / "features")]
    assert main([*args, "--epochs", "3", "--set", "hidden_dim=16", "--no-progress"]) == 0
    log = json.loads((out / "train.json").read_text())
    assert log["train"]["num_tokens"] == 5 and log["train"]["split"] == "train" and len(log["history"]) == 3
    assert log["val"] is None  # the folder has no val split: trained without validation
    assert "5 samples, 3 epochs" in capsys.readouterr().out

    run = tmp_path / "eval"
    eval_args = ["eval", "--agent", "ego_status_mlp", "--scenes", str(scene_dir), "--limit", "2"]
    eval_args += ["--cache", str(tmp_path / "cache"), "--out", str(run), "--no-progress"]
    assert main([*eval_args, "--set", "hidden_dim=16", "--checkpoint", str(out / "checkpoint.pt")]) == 0
    summary = json.loads((run / "summary.json").read_text())
    assert summary["checkpoint"] == str(out / "checkpoint.pt") and summary["agent_config"]["hidden_dim"] == 16
    # the same checkpoint into the default (256-wide) network is refused with a one-line reason
    assert (
        main([*eval_args[:-3], "--out", str(tmp_path / "bad"), "--checkpoint", str(out / "checkpoint.pt")])
        == 1
    )
    assert "does not fit agent 'ego_status_mlp'" in capsys.readouterr().err
    assert not (tmp_path / "bad").exists()
