"""Evaluation with ``--feature-cache``: the agent reads its features from the cache, and the scores are
the same as computing them."""

from __future__ import annotations

import numpy as np
import pytest

from navsim_lite.evaluation import EvaluationConfig, evaluate
from navsim_lite.evaluation.sources import SceneDirSource
from navsim_lite.registry import AgentSpec
from navsim_lite.training.feature_cache import FeatureCache
from tests.evaluation.helpers import fake_scorer_factory
from tests.features.helpers import SPLIT, write_scene_dir

pytest.importorskip("torch")


def run(tmp_path, source, name: str, feature_cache=None) -> str:
    spec = AgentSpec("ego_status_mlp", feature_cache=feature_cache)
    config = EvaluationConfig(spec, source, fake_scorer_factory, tmp_path / name, progress=False)
    evaluate(config)
    return (tmp_path / name / "scores.csv").read_text()


def test_scores_are_the_same_with_and_without_the_cache(tmp_path):
    source = SceneDirSource(write_scene_dir(tmp_path / "scenes"), SPLIT)
    agent = AgentSpec("ego_status_mlp").build(initialize=False)
    cache = FeatureCache(tmp_path / "features")
    cache.build(agent.feature_builders(), source, source.tokens())

    assert run(tmp_path, source, "cached", cache.root) == run(tmp_path, source, "computed")

    # the cached run really read the cache: altered cached features change its plans
    (shard,) = (cache.root / "ego_status_v1-v1").glob("road-a-*.npz")
    with np.load(shard, allow_pickle=False) as data:
        arrays = {k: data[k] for k in data.files}
    arrays["ego_status"] = arrays["ego_status"] + np.float32(5.0)
    np.savez(shard, **arrays)
    assert run(tmp_path, source, "altered", cache.root) != run(tmp_path, source, "computed-again")


def test_agent_spec_gives_the_agent_its_cache(tmp_path):
    agent = AgentSpec("ego_status_mlp", feature_cache=tmp_path).build(initialize=False)
    assert agent.feature_cache.root == tmp_path
    assert AgentSpec("ego_status_mlp").build(initialize=False).feature_cache is None
