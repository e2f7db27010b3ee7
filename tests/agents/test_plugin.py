"""The plugin path, proven: build the example plugins (examples/my_agent, examples/lidar_agent) as wheels,
install them into a temporary target (the venv is left alone), and in a fresh interpreter find them
through their entry points and evaluate them."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from navsim_lite.evaluation.results import read_scores_csv

REPO_ROOT = Path(__file__).resolve().parents[2]
EXAMPLES = {"my_agent": "navsim_lite_my_agent", "lidar_agent": "navsim_lite_lidar_agent"}  # folder: wheel


@pytest.fixture(scope="module")
def installed(tmp_path_factory):
    work = tmp_path_factory.mktemp("plugin")
    pip = [sys.executable, "-m", "pip", "--disable-pip-version-check", "-q"]
    target = work / "site"
    for folder, wheel_name in EXAMPLES.items():
        source = work / "src" / folder
        shutil.copytree(
            REPO_ROOT / "examples" / folder, source, ignore=shutil.ignore_patterns("build", "*.egg-info")
        )
        subprocess.run(
            [*pip, "wheel", "--no-deps", "--no-build-isolation", str(source), "-w", str(work)], check=True
        )
        (wheel,) = work.glob(f"{wheel_name}-*.whl")
        subprocess.run(
            [*pip, "install", "--no-deps", "--no-index", "--target", str(target), str(wheel)], check=True
        )
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(target), str(REPO_ROOT)]))
    return work, env


def _eval(env, scenes, split, out, cache, *args) -> subprocess.CompletedProcess:
    return subprocess.run(
        [sys.executable, "-m", "navsim_lite", "eval", "--scenes", str(scenes), "--split", split]
        + ["--cache", str(cache), "--out", str(out), "--no-progress", *args],
        env=env,
        capture_output=True,
        text=True,
    )


@pytest.mark.slow
def test_installed_plugin_is_listed_and_evaluated(installed, scene_dir):
    work, env = installed
    cli = [sys.executable, "-m", "navsim_lite"]
    listing = subprocess.run([*cli, "agents"], env=env, capture_output=True, text=True, check=True)
    assert "my_agent" in listing.stdout and "navsim-lite-my-agent" in listing.stdout
    out = work / "run"
    run = _eval(env, scene_dir, "test", out, work / "cache", "--agent", "my_agent", "--set", "deceleration=1.0",
                "--limit", "3")  # fmt: skip
    assert run.returncode == 0, run.stderr
    summary = json.loads((out / "summary.json").read_text())
    assert summary["agent"] == "my_agent" and summary["agent_reference"] == "my_agent"
    assert summary["agent_config"] == {"deceleration": 1.0, "speed_jitter": 0.0}
    assert summary["num_scenes"] == 3 and summary["metrics"]["pdms"] is not None


@pytest.mark.slow
def test_lidar_example_brakes_for_what_its_sweep_shows(installed, bundled_scenes, bundled_metric_cache):
    """docs/writing-an-agent.md's worked example on the bundled scenes: constant velocity runs into the
    queue ahead on 3 of the first 12 tokens; the LiDAR agent, which brakes for the returns in its
    corridor, hits nothing."""
    work, env = installed
    listing = subprocess.run(
        [sys.executable, "-m", "navsim_lite", "agents"], env=env, capture_output=True, text=True, check=True
    )
    assert "lidar_brake" in listing.stdout and "navsim-lite-lidar-agent" in listing.stdout
    runs = {}
    for agent in ("lidar_brake", "constant_velocity"):
        out = work / agent
        run = _eval(env, bundled_scenes, "mini", out, bundled_metric_cache, "--agent", agent, "--limit", "12")
        assert run.returncode == 0, run.stderr
        runs[agent] = {r["token"]: r for r in read_scores_csv(out / "scores.csv")}
    collided = [t for t, r in runs["constant_velocity"].items() if r["no_at_fault_collisions"] == 0.0]
    assert len(collided) == 3
    assert all(r["valid"] and r["no_at_fault_collisions"] == 1.0 for r in runs["lidar_brake"].values())
    assert all(
        runs["lidar_brake"][t]["progress_m"] < runs["constant_velocity"][t]["progress_m"] for t in collided
    )
