"""Run folders for the leaderboard tests, with hostile names: an agent and a log whose names are markup."""

from __future__ import annotations

from pathlib import Path

from navsim_lite.evaluation import EvaluationConfig, evaluate
from navsim_lite.evaluation.sources import LogsSource
from navsim_lite.registry import AgentSpec
from tests.evaluation.helpers import NoisyAgent, fake_scorer_factory
from tests.fixtures.roads import mapless_log, mapless_logs
from tests.reporting.helpers import MULTI_MODE, NOISY

HOSTILE = "<script>alert(1)</script>"
ESCAPED = "&lt;script&gt;alert(1)&lt;/script&gt;"


def logs_with_a_hostile_token():
    """tests/evaluation's four straight logs and one whose name (hence its tokens) is markup."""
    return [*mapless_logs(), mapless_log(f"evil{HOSTILE}", 5.0)]


class ScriptNameAgent(NoisyAgent):
    name = HOSTILE


def hostile_runs(root: Path) -> dict[str, Path]:
    """Run folders (fake scorer) on `logs_with_a_hostile_token`: constant velocity, noisy, a multi-modal
    agent and an agent named `HOSTILE`."""
    agents = {
        "cv": "constant_velocity",
        "noisy": NOISY,
        "multi": MULTI_MODE,
        "hostile": f"{__name__}:ScriptNameAgent",
    }
    for name, agent in agents.items():
        evaluate(
            EvaluationConfig(
                agent=AgentSpec(agent),
                source=LogsSource(logs_with_a_hostile_token(), split="test"),
                scorer_factory=fake_scorer_factory,
                out_dir=root / name,
                chunk_size=8,
                progress=False,
            )
        )
    return {name: root / name for name in agents}
