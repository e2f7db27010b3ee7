"""``--backend ray`` on a local Ray started here with 2 workers gives the local backend's results."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

from navsim_lite.evaluation import EvaluationConfig, evaluate
from navsim_lite.evaluation.sources import LogsSource
from navsim_lite.registry import AgentSpec
from tests.evaluation.helpers import fake_scorer_factory
from tests.fixtures.roads import mapless_logs

ray = pytest.importorskip("ray")
REPO_ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture
def local_ray():
    # the workers import the test helpers, so they get the checkout on their path
    path = os.pathsep.join(p for p in (str(REPO_ROOT), os.environ.get("PYTHONPATH", "")) if p)
    ray.init(
        num_cpus=2,
        include_dashboard=False,
        log_to_driver=False,
        runtime_env={"env_vars": {"PYTHONPATH": path, "OMP_NUM_THREADS": "1"}},
    )
    yield
    ray.shutdown()


@pytest.mark.slow
def test_ray_backend_matches_local(tmp_path, local_ray):
    def config(name, backend, workers):
        return EvaluationConfig(
            agent=AgentSpec("tests.evaluation.helpers:NoisyAgent"),
            source=LogsSource(mapless_logs()),
            scorer_factory=fake_scorer_factory,
            out_dir=tmp_path / name,
            seed=5,
            workers=workers,
            backend=backend,
            chunk_size=4,
            progress=False,
        )

    local = evaluate(config("local", "local", 1))
    distributed = evaluate(config("ray", "ray", 2))
    assert distributed["backend"] == "ray" and distributed["num_scenes"] == local["num_scenes"] == 28
    assert (tmp_path / "ray" / "scores.csv").read_bytes() == (tmp_path / "local" / "scores.csv").read_bytes()
