"""A run killed with SIGKILL half-way resumes with resume=True: finished chunks are kept, the rest is
computed, and the files equal those of an uninterrupted run."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

from navsim_lite.evaluation import EvaluationConfig, evaluate
from navsim_lite.evaluation.sources import LogsSource
from navsim_lite.registry import AgentSpec
from tests.evaluation.helpers import fake_scorer_factory
from tests.fixtures.roads import mapless_logs

REPO_ROOT = Path(__file__).resolve().parents[2]
RUN = """
import sys
from pathlib import Path
from navsim_lite.evaluation import EvaluationConfig, evaluate
from navsim_lite.evaluation.sources import LogsSource
from navsim_lite.registry import AgentSpec
from tests.evaluation.helpers import fake_scorer_factory
from tests.fixtures.roads import mapless_logs
evaluate(EvaluationConfig(AgentSpec("tests.evaluation.helpers:SlowAgent"), LogsSource(mapless_logs()),
         fake_scorer_factory, Path(sys.argv[1]), seed=11, chunk_size=4, progress=False,
         resume=len(sys.argv) > 2))
"""


def test_sigkill_then_resume_equals_uninterrupted(tmp_path):
    killed = tmp_path / "killed"
    env = dict(os.environ, PYTHONPATH=str(REPO_ROOT))
    process = subprocess.Popen([sys.executable, "-c", RUN, str(killed)], env=env, cwd=REPO_ROOT)
    parts = killed / "parts"
    deadline = time.monotonic() + 60
    while time.monotonic() < deadline and len(list(parts.glob("chunk-*.json"))) < 2:
        time.sleep(0.02)
    os.kill(process.pid, signal.SIGKILL)
    process.wait()
    finished = {p.name: p.read_bytes() for p in parts.glob("chunk-*.json")}
    assert 2 <= len(finished) < 7, "the run was not killed half-way"
    assert not (killed / "scores.csv").exists()
    recomputed = []
    config = EvaluationConfig(
        AgentSpec("tests.evaluation.helpers:SlowAgent"),
        LogsSource(mapless_logs()),
        fake_scorer_factory,
        killed,
        seed=11,
        chunk_size=4,
        progress=False,
        resume=True,
    )
    summary = evaluate(config, on_chunk=lambda r: recomputed.append(r.index))
    assert summary["resumed_chunks"] == len(finished) and len(recomputed) == 7 - len(finished)
    assert {p.name: p.read_bytes() for p in parts.glob("chunk-*.json") if p.name in finished} == finished

    reference = tmp_path / "reference"
    evaluate(
        EvaluationConfig(
            AgentSpec("tests.evaluation.helpers:SlowAgent"),
            LogsSource(mapless_logs()),
            fake_scorer_factory,
            reference,
            seed=11,
            chunk_size=4,
            progress=False,
        )
    )
    for name in ("scores.csv", "plans.npz"):
        assert (killed / name).read_bytes() == (reference / name).read_bytes(), name
