"""Agents that kill, hang or corrupt their worker: the run finishes, the chunk's tokens are failed with the
reason, and the scores are the same for any worker count (issue 18 items 2, 4, 5)."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import pytest

from navsim_lite.evaluation import EvaluationConfig, evaluate
from navsim_lite.evaluation.results import read_scores_csv
from navsim_lite.evaluation.sources import LogsSource
from navsim_lite.registry import AgentSpec
from tests.evaluation.helpers import fake_scorer_factory
from tests.fixtures.roads import mapless_logs

REPO_ROOT = Path(__file__).resolve().parents[2]
HOSTILE = "tests.evaluation.helpers:HostileAgent"
BAD_TOKEN = "log-2.0025"  # in chunk 4 of 7 (chunk_size 4)


def _run(tmp_path, name, action, **kwargs):
    overrides = (("misbehave_on", BAD_TOKEN), ("action", action))
    config = EvaluationConfig(
        agent=AgentSpec(HOSTILE, overrides),
        source=LogsSource(mapless_logs()),
        scorer_factory=fake_scorer_factory,
        out_dir=tmp_path / name,
        seed=3,
        chunk_size=4,
        progress=False,
        **kwargs,
    )
    summary = evaluate(config)
    return summary, {row["token"]: row for row in read_scores_csv(tmp_path / name / "scores.csv")}


def _chunk_of_bad_token(rows):
    tokens = sorted(rows)
    start = tokens.index(BAD_TOKEN) // 4 * 4
    return tokens[start : start + 4]


@pytest.mark.parametrize(
    ("action", "reason"), [("exit", "worker died: exit code 3"), ("segfault", "worker died: exit code -11")]
)
def test_a_dying_worker_costs_its_chunk_and_is_replaced(tmp_path, action, reason):
    summary, rows = _run(tmp_path, "two", action, workers=2)
    chunk = _chunk_of_bad_token(rows)
    assert len(chunk) == 4 and all(rows[t]["error"] == reason for t in chunk)
    assert summary["num_scenes"] == 28 and summary["num_failed"] == 4 + 1  # + the fake scorer's own failure
    _, alone = _run(tmp_path, "one", action, workers=1, isolate=True)
    assert alone == rows  # the same rows for one and two workers


def test_the_library_runs_one_worker_in_process_unless_asked_to_isolate(tmp_path):
    """The library's default (``isolate=False``, see `EvaluationConfig.isolate`): an agent's os._exit ends
    the caller's process, as any code it calls may; the CLI and ``isolate=True`` survive it."""
    script = (
        "import sys\n"
        "from pathlib import Path\n"
        "from tests.evaluation.test_hostile_agents import _run\n"
        "if __name__ == '__main__':\n"
        "    _run(Path(sys.argv[1]), 'in-process', 'exit')\n"
        "    print('not reached')\n"
    )
    ended = subprocess.run(
        [sys.executable, "-c", script, str(tmp_path)],
        cwd=REPO_ROOT,
        env=dict(os.environ, PYTHONPATH=str(REPO_ROOT)),
        capture_output=True,
        text=True,
    )
    assert ended.returncode == 3 and "not reached" not in ended.stdout, ended.stderr
    assert not (tmp_path / "in-process" / "summary.json").exists()
    summary, rows = _run(tmp_path, "isolated", "exit", isolate=True)
    assert rows[BAD_TOKEN]["error"] == "worker died: exit code 3" and summary["num_failed"] == 4 + 1


@pytest.mark.parametrize("workers", [1, 2])
def test_a_hanging_chunk_times_out(tmp_path, workers):
    summary, rows = _run(tmp_path, "run", "hang", workers=workers, token_timeout_s=0.5)
    chunk = _chunk_of_bad_token(rows)
    assert all(rows[t]["error"].startswith("timed out after 2 s (--token-timeout 0.5 s x 4") for t in chunk)
    assert summary["num_failed"] == 4 + 1


@pytest.mark.parametrize("action", ["system_exit", "keyboard_interrupt"])
def test_an_agent_raising_system_exit_or_keyboard_interrupt_fails_its_token_only(tmp_path, action):
    summary, rows = _run(tmp_path, "run", action)
    assert summary["num_failed"] == 1 + 1
    error = rows[BAD_TOKEN]["error"]
    assert error.startswith(
        "agent failed: SystemExit: 4" if action == "system_exit" else "agent failed: KeyboardInterrupt"
    )


def test_nan_written_into_a_built_plan_fails_its_token(tmp_path):
    summary, rows = _run(tmp_path, "run", "nan_after")
    assert summary["num_failed"] == 1 + 1
    assert rows[BAD_TOKEN]["error"].startswith("agent failed: InputError: Trajectory.poses[2] is [")
