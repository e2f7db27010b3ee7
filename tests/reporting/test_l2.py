"""L2 at 1/2/3/4 s between the plan and the human future: per token in scores.csv, means in summary.json,
for non-privileged agents only."""

from __future__ import annotations

import json

import numpy as np
import pytest

from navsim_lite.evaluation.plan_metrics import L2_COLUMNS, displacement_errors
from navsim_lite.evaluation.results import read_scores_csv
from tests.reporting.helpers import SHIFTED, fake_run


def _straight(speed: float, num_poses: int = 8, interval_s: float = 0.5) -> np.ndarray:
    poses = np.zeros((num_poses, 3))
    poses[:, 0] = speed * interval_s * np.arange(1, num_poses + 1)
    return poses


def test_displacement_at_each_horizon():
    human = _straight(10.0)
    plan = _straight(8.0)  # 2 m/s slower: 2 m behind per second
    assert displacement_errors(plan, 0.5, human) == pytest.approx(
        {"l2_1s": 2.0, "l2_2s": 4.0, "l2_3s": 6.0, "l2_4s": 8.0}
    )
    # a plan at 1 s steps is compared at the same times; one of 2 s covers 2 s only (interpolated at 1 s)
    assert displacement_errors(_straight(8.0, 4, 1.0), 1.0, human)["l2_3s"] == pytest.approx(6.0)
    short = displacement_errors(_straight(8.0, 1, 2.0), 2.0, human)
    assert short["l2_1s"] == pytest.approx(2.0) and short["l2_3s"] is None and short["l2_4s"] is None


def test_l2_columns_and_means(tmp_path):
    cv = fake_run(tmp_path / "cv", "constant_velocity")
    shifted = fake_run(tmp_path / "shifted", SHIFTED)
    for run, expected in ((cv, 0.0), (shifted, 1.0)):
        rows = [r for r in read_scores_csv(run / "scores.csv") if r["valid"]]
        assert all(r[c] == pytest.approx(expected, abs=1e-9) for r in rows for c in L2_COLUMNS)
        summary = json.loads((run / "summary.json").read_text())
        assert summary["l2_m"] == pytest.approx(
            {"1s": expected, "2s": expected, "3s": expected, "4s": expected}
        )


def test_privileged_agents_have_no_l2(tmp_path):
    human = fake_run(tmp_path / "human", "human")
    header = (human / "scores.csv").read_text().splitlines()[0].split(",")
    assert not set(L2_COLUMNS) & set(header)
    assert "l2_m" not in json.loads((human / "summary.json").read_text())
