"""Ctrl-C and kill -9 of a running eval: Ctrl-C exits 130 with one line saying what was saved and the
command that continues, and that command finishes the run; workers exit when their parent is killed
(issue 18 items 4 and 8, issue 17 item 2)."""

from __future__ import annotations

import os
import shlex
import signal
import subprocess
import sys
import time
from pathlib import Path

REPO_ROOT = Path(__file__).resolve().parents[2]
CONSOLE_SCRIPT = Path(sys.executable).with_name("navsim-lite")
ENV = dict(os.environ, PYTHONPATH=str(REPO_ROOT))
SLOW = "tests.evaluation.helpers:SlowAgent"


def _wait_for_parts(out: Path, count: int, process: subprocess.Popen, timeout_s: float = 120) -> None:
    deadline = time.monotonic() + timeout_s
    while len(list((out / "parts").glob("chunk-*.json"))) < count:
        assert process.poll() is None, process.communicate()
        assert time.monotonic() < deadline, "no part file written in time"
        time.sleep(0.05)


def test_ctrl_c_exits_130_with_the_resume_command_that_finishes_the_run(
    tmp_path, scene_dir, metric_cache_dir
):
    out = tmp_path / "run"
    command = [str(CONSOLE_SCRIPT), "eval", "--agent", SLOW, "--set", "seconds_per_token=0.4"]
    command += ["--scenes", str(scene_dir), "--cache", str(metric_cache_dir), "--chunk-size", "2"]
    command += ["--out", str(out), "--no-progress"]
    process = subprocess.Popen(
        command, env=ENV, cwd=tmp_path, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True
    )
    _wait_for_parts(out, 1, process)
    process.send_signal(signal.SIGINT)
    _, err = process.communicate(timeout=60)
    assert process.returncode == 130, err
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    saved = len(list((out / "parts").glob("chunk-*.json")))
    assert lines[0].startswith(
        f"interrupted: {2 * saved} of 10 tokens scored and saved in {out}; continue with: navsim-lite eval"
    )
    assert not (out / "summary.json").exists()
    resume = shlex.split(lines[0].split("continue with: ", 1)[1])
    assert resume[-1] == "--resume"
    finished = subprocess.run(
        [str(CONSOLE_SCRIPT), *resume[1:]], env=ENV, cwd=tmp_path, capture_output=True, text=True
    )
    assert finished.returncode == 0, finished.stderr
    assert (out / "summary.json").is_file()


def _spawned_workers(pid: int) -> list[int]:
    children = Path(f"/proc/{pid}/task/{pid}/children").read_text().split()
    return [int(c) for c in children if b"spawn_main" in Path(f"/proc/{c}/cmdline").read_bytes()]


def _alive(pid: int) -> bool:
    try:
        return Path(f"/proc/{pid}/stat").read_text().split()[2] != "Z"
    except FileNotFoundError:
        return False


RUN_TWO_WORKERS = """
import sys
from pathlib import Path
from navsim_lite.evaluation import EvaluationConfig, evaluate
from navsim_lite.evaluation.sources import LogsSource
from navsim_lite.registry import AgentSpec
from tests.evaluation.helpers import fake_scorer_factory
from tests.fixtures.roads import mapless_logs
evaluate(EvaluationConfig(AgentSpec("tests.evaluation.helpers:SlowAgent", (("seconds_per_token", "0.2"),)),
         LogsSource(mapless_logs()), fake_scorer_factory, Path(sys.argv[1]), chunk_size=2, workers=2,
         progress=False))
"""


def test_workers_exit_when_their_parent_is_killed(tmp_path):
    out = tmp_path / "run"
    process = subprocess.Popen([sys.executable, "-c", RUN_TWO_WORKERS, str(out)], env=ENV, cwd=REPO_ROOT)
    _wait_for_parts(out, 1, process)
    workers = _spawned_workers(process.pid)
    assert len(workers) == 2
    os.kill(process.pid, signal.SIGKILL)
    process.wait()
    deadline = time.monotonic() + 10
    while any(_alive(w) for w in workers) and time.monotonic() < deadline:
        time.sleep(0.1)
    assert not any(_alive(w) for w in workers), "orphaned workers are still running"
