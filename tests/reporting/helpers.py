"""Toy agents and run folders for the reporting tests (the fake scorer and logs of tests/evaluation)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from navsim_lite.agent import Trajectory
from navsim_lite.agents.constant_velocity import ConstantVelocityAgent
from navsim_lite.evaluation import EvaluationConfig, evaluate
from navsim_lite.evaluation.sources import LogsSource
from navsim_lite.registry import AgentSpec
from tests.evaluation.helpers import fake_scorer_factory
from tests.fixtures.roads import mapless_logs

MULTI_MODE = "tests.reporting.helpers:MultiModeAgent"
SHIFTED = "tests.reporting.helpers:ShiftedAgent"
NOISY = "tests.evaluation.helpers:NoisyAgent"


class MultiModeAgent(ConstantVelocityAgent):
    """Drives constant velocity and also offers a 1.5x faster mode and one 3 m to the left (off the fake
    scorer's 2 m corridor, so always worse)."""

    name = "multi_mode_cv"

    def compute_trajectory(self, agent_inputs, scenes=None, seeds=None):
        plans = []
        for plan in super().compute_trajectory(agent_inputs, scenes, seeds):
            faster, left = plan.poses.copy(), plan.poses.copy()
            faster[:, 0] *= 1.5
            left[:, 1] += 3.0
            modes = np.stack([plan.poses, faster, left])
            plans.append(Trajectory(plan.poses, plan.interval_s, modes, np.array([0.5, 0.3, 0.2])))
        return plans


class ShiftedAgent(ConstantVelocityAgent):
    """Constant velocity 1 m to the left of the human's straight line: L2 is 1 m at every horizon."""

    name = "shifted_cv"

    def compute_trajectory(self, agent_inputs, scenes=None, seeds=None):
        plans = super().compute_trajectory(agent_inputs, scenes, seeds)
        return [Trajectory(p.poses + np.array([0.0, 1.0, 0.0]), p.interval_s) for p in plans]


def fake_run(out: Path, agent: str, overrides=(), limit: int | None = None, seed: int = 0) -> Path:
    """A run of ``agent`` on the 28 tokens of tests/evaluation's four straight logs, fake scorer."""
    evaluate(
        EvaluationConfig(
            agent=AgentSpec(agent, tuple(overrides)),
            source=LogsSource(mapless_logs(), split="test"),
            scorer_factory=fake_scorer_factory,
            out_dir=out,
            seed=seed,
            chunk_size=8,
            progress=False,
            limit=limit,
        )
    )
    return out
