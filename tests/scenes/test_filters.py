import numpy as np
import pytest

from navsim_lite.scenes.filters import (
    TokenVerdict,
    constant_velocity_plan,
    filter_verdicts,
    human_plan,
    judge_token,
)
from tests.fixtures.roads import block_road_log


def _scenes():
    log = block_road_log(ego_speed=8.0, num_ticks=101)
    return [log.scene(token) for token in log.tokens()]


def test_plans_are_constant_velocity_and_the_logged_future():
    scene = _scenes()[0]
    np.testing.assert_allclose(constant_velocity_plan(scene)[:, 0], 8.0 * 0.5 * np.arange(1, 9))
    np.testing.assert_allclose(human_plan(scene)[:, 0], 8.0 * 0.5 * np.arange(1, 9))


@pytest.mark.parametrize(
    ("human", "cv", "expected"),
    [(0.5, 0.1, "human"), (0.5, 0.9, "human"), (0.95, 0.8, "constant_velocity"), (0.95, 0.79, None)],
)
def test_rules_and_their_order(human, cv, expected):
    scene = _scenes()[0]
    cv_plan = constant_velocity_plan(scene)

    def score(_, plan, interval_s):
        assert interval_s == 0.5
        return cv if np.array_equal(plan, cv_plan) else human

    # The human plan equals the constant-velocity plan on this road: tell them apart by a tiny shift.
    scene.ego.x[scene.current_index + 5] += 1e-3
    verdict = judge_token(scene, score)
    assert verdict.removed_by == expected
    assert (verdict.human_pdms, verdict.cv_pdms) == (human, cv)


def test_report_counts_each_rule_and_keeps_split_order():
    verdicts = [
        TokenVerdict("a.0015", 0.1, 0.9, "human"),
        TokenVerdict("a.0020", 0.9, 0.3, None),
        TokenVerdict("a.0025", 0.9, 0.9, "constant_velocity"),
        TokenVerdict("a.0030", 0.95, 0.5, None),
    ]
    report = filter_verdicts(verdicts)
    assert report.removed == {"human": 1, "constant_velocity": 1}
    assert report.kept == ["a.0020", "a.0030"]
    assert report.to_json()["num_input"] == 4 and report.to_json()["num_kept"] == 2
