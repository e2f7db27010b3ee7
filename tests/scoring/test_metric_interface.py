"""The metric interface: every metric is a module with NAME and evaluate(rows, terms) listed by its score
formula; adding one is adding a module and one line in the list (done here with a toy metric)."""

import types

import numpy as np
import pytest

from navsim_lite.metrics import ep, epdms, pdms
from navsim_lite.metrics.base import Explanation, MetricOutput, explained_rows
from navsim_lite.scoring import ScoringScene, score_plans, score_scenes


def _scene(load_case, name="s01_follow_lane"):
    case = load_case(name)
    plan = np.asarray(case["agent_trajectory"]["poses"], dtype=np.float64)
    reference = np.asarray(case["pdm_closed_trajectory"]["poses"], dtype=np.float64)
    return ScoringScene.from_case(case, name), plan, reference


def _toy_metric():
    """Speed at 4 s below 5 m/s: a multiplier that fails proposals still fast at the end of the horizon."""

    def evaluate(rows, terms):
        final_speed = rows.speeds[:, -1]
        values = np.where(final_speed > 5.0, 0.0, 1.0)
        explanations = [
            (p, Explanation("final_speed", rows.num_steps - 1, 4.0, f"{final_speed[p]:.1f} m/s at 4 s"))
            for p in explained_rows(values < 1.0, rows.explain)
        ]
        return MetricOutput(values, explanations)

    return types.SimpleNamespace(NAME="final_speed", evaluate=evaluate)


def test_every_listed_metric_has_the_one_signature_and_documents_its_shapes():
    for formula in (pdms, epdms):
        names = [metric.NAME for metric in formula.METRICS]
        assert len(set(names)) == len(names)
        assert set(formula.MULTIPLIERS) | set(formula.WEIGHTS) <= set(names)
        # EP is masked by the multipliers, so it comes after all of them
        assert all(names.index(m) < names.index("ego_progress") for m in formula.MULTIPLIERS)
        for metric in formula.METRICS:
            assert callable(metric.evaluate) and "Shapes" in metric.__doc__, metric.NAME


def test_a_toy_metric_is_one_line_in_the_list_and_enters_scores_columns_and_explanations(
    load_case, monkeypatch
):
    scene, plan, reference = _scene(load_case)
    slow = plan * np.array([0.2, 1.0, 1.0])
    before = score_plans(scene, np.stack([plan, slow]), 0.5, reference)
    toy = _toy_metric()
    at = pdms.METRICS.index(ep)  # a multiplier goes before EP, which it masks
    monkeypatch.setattr(pdms, "METRICS", (*pdms.METRICS[:at], toy, *pdms.METRICS[at:]))
    monkeypatch.setattr(pdms, "MULTIPLIERS", (*pdms.MULTIPLIERS, toy.NAME))
    after = score_plans(scene, np.stack([plan, slow]), 0.5, reference)
    final_speed = after.other_metrics["final_speed"]
    assert final_speed.tolist() == [0.0, 1.0]  # the logged plan keeps 10 m/s, the slow one ends at 2 m/s
    assert after.columns[-2:] == ("final_speed", "score") and after.rows()[0]["final_speed"] == 0.0
    assert after.score[0] == 0.0 and before.score[0] > 0.0
    # the reference is fast at 4 s too, so its masked progress is 0 and the slow plan is normalised by its own
    assert after.reference.other_metrics["final_speed"].tolist() == [0.0]
    assert before.ego_progress[1] < 1.0 and after.ego_progress[1] == 1.0
    assert before.ego_progress[0] > 0.0 and after.ego_progress[0] == 0.0  # masked, as NC and DAC mask it
    metrics_explained = [e.metric for e in after.explanations[0]]
    assert metrics_explained.index("final_speed") == metrics_explained.index("ego_progress") - 1  # list order
    assert "final_speed" not in [e.metric for e in after.explanations[1]]
    # the new column follows the proposals through batching and splitting
    batched = score_scenes([scene, scene], [np.stack([plan, slow]), slow[None]], [reference, reference])
    assert batched[0].other_metrics["final_speed"].tolist() == [0.0, 1.0]
    assert batched[1].other_metrics["final_speed"].tolist() == [1.0]
    assert after.select([1]).other_metrics["final_speed"].tolist() == [1.0]
    assert after.reference.other_metrics["final_speed"].shape == (1,)


def test_metrics_evaluated_in_list_order_see_the_earlier_terms(load_case, monkeypatch):
    scene, plan, reference = _scene(load_case)
    seen = []

    def evaluate(rows, terms):
        seen.append(tuple(terms))
        return MetricOutput(np.ones(rows.num_rows))

    monkeypatch.setattr(
        epdms, "METRICS", (*epdms.METRICS, types.SimpleNamespace(NAME="probe", evaluate=evaluate))
    )
    score_plans(scene, plan[None], 0.5, reference, version="v2")
    assert seen == [tuple(metric.NAME for metric in epdms.METRICS[:-1])]


def test_a_multiplier_listed_after_ep_is_a_clear_error(load_case, monkeypatch):
    scene, plan, reference = _scene(load_case)
    toy = _toy_metric()
    monkeypatch.setattr(pdms, "METRICS", (*pdms.METRICS, toy))
    monkeypatch.setattr(pdms, "MULTIPLIERS", (*pdms.MULTIPLIERS, toy.NAME))
    with pytest.raises(ValueError, match="list those metrics before ep"):
        score_plans(scene, plan[None], 0.5, reference)
