"""``navsim-lite compare RUN_A RUN_B``: paired per-token differences with intervals and p-values, the
tokens that differ most, and the refusal of runs that are not comparable."""

from __future__ import annotations

import json
import shutil

import pytest

from navsim_lite.cli import main
from navsim_lite.evaluation.results import SUB_SCORES, read_scores_csv
from tests.reporting.helpers import NOISY, fake_run


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    root = tmp_path_factory.mktemp("runs")
    fake_run(root / "cv", "constant_velocity")
    fake_run(root / "noisy", NOISY)
    fake_run(root / "cv_first10", "constant_velocity", limit=10)
    return root


def _compare(capsys, *args) -> tuple[int, str, str]:
    code = main(["compare", *map(str, args)])
    captured = capsys.readouterr()
    return code, captured.out, captured.err


def test_paired_differences_of_every_metric(runs, capsys):
    code, out, _ = _compare(capsys, runs / "cv", runs / "noisy", "--format", "json", "--top", "3")
    assert code == 0
    comparison = json.loads(out)
    metrics = {m["metric"]: m for m in comparison["metrics"]}
    assert list(metrics) == ["pdms", *SUB_SCORES]
    cv, noisy = (json.loads((runs / r / "summary.json").read_text())["metrics"] for r in ("cv", "noisy"))
    pdms = metrics["pdms"]
    assert pdms["num_tokens"] == 27 and pdms["num_excluded"] == 1  # the token the fake scorer fails
    assert pdms["mean_difference"] == pytest.approx(cv["pdms"] - noisy["pdms"])
    assert pdms["ci"][0] <= pdms["mean_difference"] <= pdms["ci"][1]
    assert pdms["significant"] and pdms["p_value"] < 0.01  # noise of 1.5 m leaves the 2 m corridor
    assert metrics["comfort"]["mean_difference"] == 0.0 and metrics["comfort"]["p_value"] == 1.0


def test_the_tokens_that_differ_most(runs, capsys):
    code, out, _ = _compare(capsys, runs / "cv", runs / "noisy", "--format", "json", "--top", "3")
    tokens = json.loads(out)["tokens"]
    assert len(tokens) == 3
    gaps = [abs(t["difference"]) for t in tokens]
    assert gaps == sorted(gaps, reverse=True)
    rows = {r["token"]: r for r in read_scores_csv(runs / "noisy" / "scores.csv")}
    biggest = tokens[0]
    assert biggest["second"] == rows[biggest["token"]]["score"]
    assert biggest["changed"]["drivable_area_compliance"] == [1.0, 0.0]  # noisy left the corridor
    assert "comfort" not in biggest["changed"]


def test_markdown_names_the_test_and_the_changed_sub_scores(runs, capsys):
    code, out, _ = _compare(capsys, runs / "cv", runs / "noisy")
    assert code == 0
    assert "| PDMS | 27 |" in out and "sign-flip permutation test" in out
    assert "DAC 100.0 → 0.0" in out
    assert out.count("\n| log-") == 10  # --top defaults to 10


@pytest.mark.parametrize(
    ("field", "change"),
    [
        ("split_fingerprint", lambda s: s.update(split_fingerprint="another split")),
        ("scorer.profile", lambda s: s["scorer"].update(profile="corrected")),
    ],
)
def test_runs_of_other_splits_or_scorers_are_refused(runs, tmp_path, capsys, field, change):
    other = shutil.copytree(runs / "noisy", tmp_path / "noisy")
    summary = json.loads((other / "summary.json").read_text())
    change(summary)
    (other / "summary.json").write_text(json.dumps(summary))
    code, _, err = _compare(capsys, runs / "cv", other)
    assert code == 1
    assert err.count("\n") == 1 and str(runs / "cv") in err and str(other) in err
    assert f"summary.json field {field!r} differs" in err


def test_runs_of_other_tokens_are_refused(runs, capsys):
    code, _, err = _compare(capsys, runs / "cv", runs / "cv_first10")
    assert code == 1
    assert "scores.csv field 'token' differs (18 tokens only in the first, 0 only in the second" in err


def test_a_run_missing_a_token_is_an_error_not_a_smaller_average(runs, tmp_path, capsys):
    cut = shutil.copytree(runs / "cv", tmp_path / "cut")
    lines = (cut / "scores.csv").read_text().splitlines(keepends=True)
    (cut / "scores.csv").write_text("".join(lines[:-1]))  # the last token's row lost
    code, _, err = _compare(capsys, runs / "noisy", cut)
    assert code == 1 and err.count("\n") == 1
    assert "27 token rows, but summary.json says num_scenes 28: the run is incomplete" in err
    (cut / "scores.csv").write_text("".join(lines + lines[-1:]))  # a token twice
    code, _, err = _compare(capsys, runs / "noisy", cut)
    assert code == 1 and "has more than one row" in err
