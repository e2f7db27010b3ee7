"""Every mode of a multi-modal agent is scored: oracle, mean, driven-is-best and diversity per token and in
summary.json; single-mode agents' files are unchanged by it."""

from __future__ import annotations

import csv
import io
import json

import numpy as np
import pytest

from navsim_lite.agent import Trajectory
from navsim_lite.evaluation import EvaluationConfig, evaluate
from navsim_lite.evaluation.plan_metrics import MODE_COLUMNS, endpoint_diversity, mode_columns
from navsim_lite.evaluation.results import read_scores_csv
from navsim_lite.evaluation.scoring import default_scorer_factory
from navsim_lite.evaluation.sources import SceneDirSource
from navsim_lite.registry import AgentSpec
from tests.reporting.helpers import MULTI_MODE, fake_run


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    root = tmp_path_factory.mktemp("runs")
    return fake_run(root / "cv", "constant_velocity"), fake_run(root / "multi", MULTI_MODE)


def test_every_mode_is_scored_per_token(runs):
    rows = [r for r in read_scores_csv(runs[1] / "scores.csv") if r["valid"]]
    assert len(rows) == 27
    for row in rows:
        assert row["num_modes"] == 3
        assert row["oracle_score"] >= row["score"] >= 0.0  # the left mode leaves the corridor: 0
        assert row["oracle_score"] >= row["mean_mode_score"] >= row["score"] / 3
        assert row["driven_is_best"] == (row["score"] >= row["oracle_score"])
    # the faster mode gets further on logs 1 and 2 (3 and 8 m/s); ties at 0 and 12.5 m/s count as best
    best = {r["token"].split(".")[0] for r in rows if r["driven_is_best"]}
    assert best == {"log-0", "log-3"}
    standing = next(r for r in rows if r["token"].startswith("log-0"))
    assert standing["mode_diversity_m"] == pytest.approx(2.0)  # endpoints 0, 0 and 3 m apart


def test_summary_has_the_mode_means(runs):
    summary = json.loads((runs[1] / "summary.json").read_text())
    rows = [r for r in read_scores_csv(runs[1] / "scores.csv") if r["valid"]]
    modes = summary["modes"]
    assert modes["k"] == 3 and modes["num_tokens"] == 27
    assert modes["driven_pdms"] == pytest.approx(summary["metrics"]["pdms"])
    assert modes["oracle_pdms"] == pytest.approx(np.mean([r["oracle_score"] for r in rows]))
    assert modes["oracle_pdms"] >= modes["driven_pdms"] >= modes["mean_pdms"]
    assert modes["driven_is_best_rate"] == pytest.approx(14 / 27)
    assert modes["diversity_m"] == pytest.approx(np.mean([r["mode_diversity_m"] for r in rows]))


def _without_columns(text: str, dropped) -> str:
    table = list(csv.reader(io.StringIO(text)))
    keep = [i for i, name in enumerate(table[0]) if name not in dropped]
    buffer = io.StringIO()
    csv.writer(buffer, lineterminator="\n").writerows([[line[i] for i in keep] for line in table])
    return buffer.getvalue()


def test_single_mode_agents_are_unaffected(runs):
    single, multi = runs
    single_csv = (single / "scores.csv").read_text()
    assert not set(MODE_COLUMNS) & set(single_csv.splitlines()[0].split(","))
    # the multi-mode agent drives the same plans: its other columns are byte for byte the single-mode run's
    assert _without_columns((multi / "scores.csv").read_text(), MODE_COLUMNS) == single_csv
    one, other = (json.loads((run / "summary.json").read_text()) for run in runs)
    assert "modes" not in one
    assert "modes" in other
    for key in ("modes", "durations", "agent", "agent_reference"):
        one.pop(key, None)
        other.pop(key)
    assert one == other


def test_mode_columns_of_one_token():
    modes = np.zeros((2, 8, 3))
    modes[1, :, 1] = 4.0
    assert endpoint_diversity(modes[:1]) == 0.0
    columns = mode_columns(0.5, np.array([0.5, 0.9]), modes)
    assert columns == {
        "num_modes": 2,
        "oracle_score": 0.9,
        "mean_mode_score": 0.7,
        "driven_is_best": False,
        "mode_diversity_m": 4.0,
    }


def test_real_scorer_scores_the_modes_in_one_batch_as_each_alone(scene_dir, metric_cache_dir, tmp_path):
    """The metric cache scorer's batched path gives each mode the score it gets when driven alone."""
    source = SceneDirSource(scene_dir, "test")
    factory = default_scorer_factory(source, metric_cache_dir)
    evaluate(
        EvaluationConfig(
            AgentSpec(MULTI_MODE), source, factory, tmp_path / "run", limit=2, chunk_size=2, progress=False
        )
    )
    rows = read_scores_csv(tmp_path / "run" / "scores.csv")
    scorer = factory()
    for row in rows:
        assert row["valid"]
        scene = source.scene(row["token"])
        (plan,) = AgentSpec(MULTI_MODE).build().compute_trajectory([scene.agent_input()])
        alone = [scorer.score(scene, Trajectory(mode, plan.interval_s))["score"] for mode in plan.modes]
        batched = scorer.score_modes(scene, plan.modes, plan.interval_s)
        assert batched.tolist() == alone  # exactly: candidate semantics score each mode independently
        assert row["oracle_score"] == max(alone) and row["mean_mode_score"] == pytest.approx(np.mean(alone))
        assert alone[0] == row["score"]  # mode 0 is the driven plan
