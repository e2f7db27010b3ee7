"""The console script never shows a traceback: usage errors print click's usage and exit 2, and a table of
hostile or broken inputs each gives one ``error:`` line and a non-zero exit (issue 17 items 1 and 3, issue
18 items 1, 9, 10, 11)."""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from tests.conftest import SHARED_DIR
from tests.evaluation.helpers import NoisyAgent, fake_scorer_factory
from tests.fixtures.roads import mapless_logs

REPO_ROOT = Path(__file__).resolve().parents[2]
CONSOLE_SCRIPT = Path(sys.executable).with_name("navsim-lite")
ENV = dict(os.environ, PYTHONPATH=str(REPO_ROOT))


def _parity_cases() -> Path:
    """../shared/parity/cases; a test that copies a case skips where it is absent, as `shared_dir` does."""
    cases = SHARED_DIR / "parity" / "cases"
    if not cases.is_dir():
        pytest.skip(
            f"parity cases not found at {cases} (set NAVSIM_LITE_SHARED to the location of ../shared)"
        )
    return cases


def _cli(*args, cwd=None) -> subprocess.CompletedProcess:
    return subprocess.run(
        [str(CONSOLE_SCRIPT), *map(str, args)], env=ENV, cwd=cwd, capture_output=True, text=True
    )


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["eval", "--agnt", "human"], "No such option: --agnt"),
        (["evl"], "No such command 'evl'"),
        (["eval", "--agent", "human", "--workers", "0"], "Invalid value for '--workers'"),
    ],
)
def test_usage_errors_print_usage_and_exit_2(args, message):
    result = _cli(*args)
    assert result.returncode == 2, result.stderr
    assert "Usage: navsim-lite" in result.stderr and message in result.stderr
    assert "Traceback" not in result.stderr


def _index(root: Path, text: str, log: Path | None = None) -> Path:
    root.mkdir(parents=True, exist_ok=True)
    if log is not None:
        shutil.copy(log, root / log.name)
    (root / "index.json").write_text(text)
    return root


def _case(path: Path, change) -> Path:
    case = json.loads((_parity_cases() / "c01_rear_end_slow_lead.json").read_text())
    change(case)
    path.write_text(json.dumps(case))
    return path


def _hostile_inputs(tmp_path: Path, scene_dir: Path):
    """(name, command arguments, text the one line must hold)."""
    log = scene_dir / "road-a.mcap"
    index = {"format": "navsim-lite-scene-set/1", "logs": {"road-a": log.name}}
    run_dir = tmp_path / "run-not-object"
    run_dir.mkdir()
    (run_dir / "run.json").write_text("[1, 2, 3]")
    a_file = tmp_path / "a-file"
    a_file.write_text("x")
    eval_args = ["eval", "--agent", "constant_velocity", "--scenes", scene_dir, "--no-progress"]
    eval_args += ["--cache", tmp_path / "cache"]
    bomb = tmp_path / "bomb.pkl"
    bomb.write_bytes(b"cbuiltins\nbytearray\n(J\x00\x00\x00\x40tR.")  # bytearray(2**30)
    range_bomb = tmp_path / "range.pkl"
    range_bomb.write_bytes(b"cbuiltins\nlist\n(cbuiltins\nrange\n(J\x00\x00\x00\x7ftRtR.")
    far_points = [
        (
            f"a CommonRoad coordinate of {value}",
            ["scenes", "import", "commonroad", _far_commonroad(tmp_path, value), "--out", tmp_path / value],
            message,
        )
        for value, message in (
            ("1e7", "lanelet 2.leftBound.point[3].x: value 1e+07 is 1e+07 m from"),
            ("1e10", "lanelet 2.leftBound.point[3].x: value 1e+10 lies outside the world"),
            ("1e300", "lanelet 2.leftBound.point[3].x: value 1e+300 lies outside the world"),
            ("NaN", "lanelet 2.leftBound.point[3].x: value 'NaN' is not finite"),
        )
    ]
    return [
        *far_points,
        (
            "index nested 200000 deep",
            ["scenes", "info", _index(tmp_path / "deep", "[" * 200_000 + "]" * 200_000)],
            "index.json: index: cannot be read as JSON",
        ),
        (
            "index with a 5000-digit integer",
            ["scenes", "info", _index(tmp_path / "digits", '{"format": ' + "9" * 5000 + "}")],
            "cannot be read as JSON",
        ),
        (
            "index with a duplicate token",
            [
                "scenes",
                "info",
                _index(
                    tmp_path / "dup",
                    json.dumps(
                        {
                            **index,
                            "splits": {"test": ["road-a.0015", "road-a.0015"]},
                        }
                    ),
                    log,
                ),
            ],
            "token 'road-a.0015' is listed twice",
        ),
        (
            "index with a tick that is not a token",
            [
                "scenes",
                "info",
                _index(
                    tmp_path / "tick",
                    json.dumps({**index, "splits": {"test": ["road-a.0016"]}}),
                    log,
                ),
            ],
            "'road-a.0016' is not a scene token of log 'road-a'",
        ),
        (
            "run.json that is not an object",
            [*eval_args, "--out", run_dir, "--resume"],
            "run.json: holds a JSON list, expected an object",
        ),
        ("--out that is a file", [*eval_args, "--out", a_file], "error: "),
        (
            "--token-timeout of 0",
            [*eval_args, "--out", tmp_path / "t0", "--token-timeout", "0"],
            "--token-timeout 0.0: expected",
        ),
        (
            "an agent whose initialize() raises",
            [*eval_args, "--agent", "tests.evaluation.helpers:FailingInitAgent", "--out", tmp_path / "init"],
            "RuntimeError: no weights today",
        ),
        (
            "score-cases nested 200000 deep",
            ["score-cases", _write(tmp_path / "deep.json", "[" * 200_000 + "]" * 200_000)],
            "RecursionError",
        ),
        (
            "score-cases with a 5000-digit integer",
            ["score-cases", _write(tmp_path / "digits.json", '{"timestamp_us": ' + "9" * 5000 + "}")],
            "not a readable JSON case",
        ),
        (
            "score-cases timestamp_us 1e30",
            ["score-cases", _case(tmp_path / "late.json", lambda c: c.update(timestamp_us=10**30))],
            "timestamp_us: must be an integer number of microseconds in [0, 2**62)",
        ),
        (
            "score-cases interval 1e-300",
            [
                "score-cases",
                _case(tmp_path / "tiny.json", lambda c: c["agent_trajectory"].update(interval_length=1e-300)),
            ],
            "interval_length: must be a number of seconds in [0.01, 10]",
        ),
        (
            "score-cases interval Infinity",
            [
                "score-cases",
                _write(
                    tmp_path / "inf.json",
                    (tmp_path / "tiny.json")
                    .read_text()
                    .replace('"interval_length": 1e-300', '"interval_length": Infinity'),
                ),
            ],
            "got inf",
        ),
        (
            "a pickle asking for a 1 GiB bytearray",
            ["scenes", "import", "scenarionet", bomb, "--out", tmp_path / "imp1"],
            "builtins.bytearray asks for 1073741824 elements",
        ),
        (
            "a pickle asking for list(range(2**31))",
            ["scenes", "import", "scenarionet", range_bomb, "--out", tmp_path / "imp2"],
            "builtins.range asks for",
        ),
    ]


def _far_commonroad(tmp_path: Path, value: str) -> Path:
    """A CommonRoad scenario whose map's far corner lies at x = ``value``."""
    from tests.scenes.test_importers import _cr_xml

    path = tmp_path / f"far-{value}.xml"
    path.write_text(_cr_xml(states=76).replace("<x>150</x><y>7.0</y>", f"<x>{value}</x><y>7.0</y>", 1))
    return path


def _write(path: Path, text: str) -> Path:
    path.write_text(text)
    return path


def test_hostile_inputs_give_one_line_and_a_non_zero_exit(tmp_path, scene_dir):
    failures = []
    for name, args, expected in _hostile_inputs(tmp_path, scene_dir):
        result = _cli(*args, cwd=tmp_path)
        lines = result.stderr.strip().splitlines()
        ok = (
            result.returncode != 0
            and len(lines) == 1
            and lines[0].startswith("error: ")
            and expected in lines[0]
        )
        if not ok:
            failures.append(f"{name}: exit {result.returncode}, stderr {result.stderr[-600:]!r}")
    assert not failures, "\n".join(failures)


def test_score_cases_check_prints_a_verdict_per_tolerance_and_exits_1_on_a_mismatch(tmp_path):
    for name in ("c01_rear_end_slow_lead.json", "c01_rear_end_slow_lead.out.json"):
        shutil.copy(_parity_cases() / name, tmp_path / name)
    passed = _cli("score-cases", tmp_path, "--check", "--out", tmp_path / "out.jsonl")
    assert passed.returncode == 0, passed.stderr
    assert passed.stderr.count("pass  ") == 4 and "FAIL" not in passed.stderr
    expected = tmp_path / "c01_rear_end_slow_lead.out.json"
    oracle = json.loads(expected.read_text())
    oracle["agent"]["ego_progress"] += 1e-6
    expected.write_text(json.dumps(oracle))
    failed = _cli("score-cases", tmp_path, "--check", "--out", tmp_path / "out.jsonl")
    assert failed.returncode == 1
    assert "FAIL  EP, PDMS and raw progress <= 1e-9: 1e-06 in case c01_rear_end_slow_lead" in failed.stderr
    assert "pass  simulated states <= 1e-4 m" in failed.stderr


def test_a_hostile_benchmark_id_cannot_write_outside_out(tmp_path):
    from tests.scenes.test_importers import _cr_xml

    source = tmp_path / "evil.xml"
    source.write_text(
        _cr_xml(states=76).replace('benchmarkID="TEST_Road-1_1_T-1"', 'benchmarkID="../../../../escaped/x"')
    )
    out = tmp_path / "a" / "b" / "out"
    result = _cli("scenes", "import", "commonroad", source, "--out", out)
    assert result.returncode == 0, result.stderr
    assert not list(tmp_path.rglob("escaped*")) and not list((tmp_path / "a").glob("*.mcap"))
    assert [p.name for p in (out / "imported").glob("*.mcap")] == ["____________escaped_x-ego10.mcap"]
    bad_split = _cli("scenes", "import", "commonroad", source, "--out", out, "--split", "../up")
    assert bad_split.returncode == 1 and "--split '../up': use letters" in bad_split.stderr


def test_eval_in_which_every_token_failed_prints_its_result_and_exits_1(tmp_path, scene_dir):
    out = tmp_path / "run"
    result = _cli(
        *["eval", "--agent", "tests.evaluation.helpers:WrongShapeAgent", "--scenes", scene_dir],
        *["--limit", "3", "--no-progress", "--cache", tmp_path / "cache", "--out", out],
    )
    assert result.returncode == 1, result.stderr
    assert result.stderr.strip().splitlines() == [
        f"error: every token failed; the reasons are in {out / 'scores.csv'}'s error column"
    ]
    assert "wrong_shape: PDMS n/a on the first 3 tokens of" in result.stdout
    assert ": 0 of 3 tokens scored, 3 failed" in result.stdout
    assert (out / "summary.json").is_file()  # the run is complete, with the reasons
    assert (out / "scores.csv").read_text().count("compute_trajectory returned a ndarray") == 3


class MarkupNameAgent(NoisyAgent):
    name = "x[/][/]"  # as rich markup: the bar's label "x", or MarkupError for the tag that closes nothing


def test_user_strings_reach_rich_as_text(tmp_path, capsys):
    """Agent names, file and case names go to progress bars and tables as they are, not as markup."""
    from navsim_lite.evaluation import EvaluationConfig, evaluate
    from navsim_lite.evaluation.sources import LogsSource
    from navsim_lite.registry import AgentSpec

    summary = evaluate(
        EvaluationConfig(
            agent=AgentSpec(f"{__name__}:MarkupNameAgent"),
            source=LogsSource(mapless_logs()),
            scorer_factory=fake_scorer_factory,
            out_dir=tmp_path / "run",
            progress=True,
        )
    )
    assert summary["agent"] == "x[/][/]" and "x[/][/] " in capsys.readouterr().out
    cases = tmp_path / "cases[bold]"  # markup would swallow the tag and embolden the rest
    cases.mkdir()
    for name in ("one.json", "two.json"):
        (cases / name).write_text("{}")
    scored = _cli("score-cases", cases)
    assert scored.returncode == 1 and "Traceback" not in scored.stderr, scored.stderr
    assert f"error: {cases / 'one.json'}" in scored.stderr, scored.stderr
    assert "error: 2 of 2 case(s) failed" in scored.stderr
