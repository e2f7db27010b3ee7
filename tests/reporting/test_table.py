"""``navsim-lite report table``: the headline table with bootstrap intervals, seed groups, paired
comparisons; and the mode columns of the HTML leaderboard."""

from __future__ import annotations

import json
import re

import pytest

from navsim_lite.cli import main
from navsim_lite.leaderboard import load_runs
from navsim_lite.leaderboard.report import render_report
from tests.reporting.helpers import MULTI_MODE, NOISY, fake_run


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    root = tmp_path_factory.mktemp("runs")
    fake_run(root / "cv", "constant_velocity")
    fake_run(root / "cv2", "constant_velocity")
    fake_run(root / "cv_first10", "constant_velocity", limit=10)
    fake_run(root / "noisy0", NOISY, seed=0)
    fake_run(root / "noisy1", NOISY, seed=1)
    fake_run(root / "noisy_calm", NOISY, overrides=[("lateral_noise", "0.5")])
    fake_run(root / "multi", MULTI_MODE)
    return root


def _table(capsys, *args) -> tuple[int, str, str]:
    code = main(["report", "table", *map(str, args)])
    captured = capsys.readouterr()
    return code, captured.out, captured.err


def _summary(run) -> dict:
    return json.loads((run / "summary.json").read_text())


def test_markdown_table_with_intervals(runs, capsys):
    code, out, _ = _table(capsys, runs / "noisy0", runs / "cv")
    assert code == 0
    lines = out.splitlines()
    assert lines[0] == "| agent | tokens | NC | DAC | DDC | TTC | EP | C | PDMS |"
    assert lines[1] == "| :-- | --: | --: | --: | --: | --: | --: | --: | --: |"
    assert [line.split(" | ")[0] for line in lines[2:4]] == ["| constant_velocity", "| noisy"]  # best first
    summary = _summary(runs / "noisy0")
    low, high = summary["confidence_intervals"]["metrics"]["pdms"]
    pdms = summary["metrics"]["pdms"]
    assert lines[3].endswith(f"| **{100 * pdms:.1f}** [{100 * low:.1f}, {100 * high:.1f}] |")
    assert lines[3].split(" | ")[1] == "27"  # valid tokens
    assert re.fullmatch(r"\d+\.\d \[\d+\.\d, \d+\.\d\]", lines[3].split(" | ")[3])  # DAC
    assert "95% percentile bootstrap over tokens, 2,000 resamples, seed 0" in out
    assert "±" not in out and "Note:" not in out


def test_json_to_a_file(runs, tmp_path, capsys):
    out = tmp_path / "table.json"
    code, printed, _ = _table(capsys, runs / "cv", runs / "noisy0", "--format", "json", "--out", out)
    assert code == 0 and str(out) in printed
    table = json.loads(out.read_text())
    assert table["bootstrap"]["resamples"] == 2000
    cv = table["rows"][0]
    assert cv["agent"] == "constant_velocity" and cv["num_tokens"] == 28 and cv["num_valid"] == 27
    assert cv["metrics"]["pdms"]["mean"] == pytest.approx(_summary(runs / "cv")["metrics"]["pdms"])
    assert cv["metrics"]["pdms"]["std"] is None and cv["modes"] is None


def test_seed_replicas_give_mean_and_std(runs, capsys):
    code, out, _ = _table(capsys, runs / "noisy0", runs / "noisy1", runs / "cv", "--seeds-group-by", "agent")
    assert code == 0
    lines = out.splitlines()
    assert lines[0].startswith("| agent | seeds | tokens |")
    noisy = next(line for line in lines if line.startswith("| noisy |"))
    assert noisy.split(" | ")[1] == "2"
    means = [_summary(runs / r)["metrics"]["pdms"] for r in ("noisy0", "noisy1")]
    mean, std = sum(means) / 2, abs(means[0] - means[1]) / 2**0.5
    assert re.search(rf"\| \*\*{100 * mean:.1f}\*\* ± {100 * std:.1f} \[\d+\.\d, \d+\.\d\] \|$", noisy)
    assert "standard deviation of the mean over training seeds" in out


def test_seed_groups_refuse_runs_that_are_not_replicas(runs, capsys):
    code, _, err = _table(capsys, runs / "noisy0", runs / "noisy_calm", "--seeds-group-by", "agent")
    assert code == 1 and "differ in their agent config" in err
    code, _, err = _table(capsys, runs / "cv", runs / "cv2", "--seeds-group-by", "agent")
    assert code == 1 and "same checkpoint and seed" in err
    code, _, err = _table(capsys, runs / "cv", "--seeds-group-by", "checkpoint")
    assert code == 1 and "expected one of agent" in err


def test_a_config_field_only_one_run_knows_does_not_split_seed_replicas(runs, tmp_path, capsys):
    """A field added to (or dropped from) the config class between two runs cannot have made them differ."""
    import shutil

    older = tmp_path / "noisy1_older_code"
    shutil.copytree(runs / "noisy1", older)
    summary = _summary(older)
    summary["agent_config"]["a_field_since_removed"] = 32
    (older / "summary.json").write_text(json.dumps(summary))
    code, out, err = _table(capsys, runs / "noisy0", older, "--seeds-group-by", "agent")
    assert code == 0, err
    assert "| noisy | 2 |" in out


def test_paired_comparison(runs, capsys):
    code, out, _ = _table(capsys, runs / "cv", runs / "noisy0", "--paired", "constant_velocity", "noisy")
    assert code == 0
    row = next(line for line in out.splitlines() if line.startswith("| constant_velocity − noisy |"))
    cells = row.strip("| ").split(" | ")
    assert cells[1] == "27" and cells[2].startswith("+") and cells[5] == "yes"
    assert float(cells[4].removeprefix("< ")) < 0.01  # p
    labels = ("constant_velocity (cv)", "constant_velocity (cv2)")
    code, out, _ = _table(capsys, runs / "cv", runs / "cv2", "--paired", *labels)
    assert code == 0
    assert (
        "| constant_velocity (cv) − constant_velocity (cv2) | 27 | +0.0 | [+0.0, +0.0] | 1.0000 | no |" in out
    )
    code, _, err = _table(capsys, runs / "cv", runs / "noisy0", "--paired", "constant_velocity", "nobody")
    assert code == 1 and "no row 'nobody'" in err


def test_paired_comparison_refuses_different_tokens(runs, capsys):
    labels = ("constant_velocity (cv)", "constant_velocity (cv_first10)")
    code, _, err = _table(capsys, runs / "cv", runs / "cv_first10", "--paired", *labels)
    assert code == 1
    assert "scored on different tokens (18 only in constant_velocity (cv), 0 only in" in err


def test_table_notes_different_token_sets(runs, capsys):
    code, out, _ = _table(capsys, runs / "cv", runs / "cv_first10")
    assert code == 0 and "Note: the runs were scored on different tokens." in out


def test_mode_columns_in_the_tables(runs, capsys):
    code, out, _ = _table(capsys, runs / "multi", runs / "cv")
    assert code == 0
    lines = out.splitlines()
    assert lines[0].endswith("| PDMS | oracle PDMS | mode-mean PDMS | driven = best % | diversity (m) |")
    modes = _summary(runs / "multi")["modes"]
    multi = next(line for line in lines if line.startswith("| multi_mode_cv |"))
    assert multi.endswith(
        f"| {100 * modes['oracle_pdms']:.1f} | {100 * modes['mean_pdms']:.1f} | "
        f"{100 * modes['driven_is_best_rate']:.1f} | {modes['diversity_m']:.2f} |"
    )
    assert next(line for line in lines if line.startswith("| constant_velocity |")).endswith(
        "| – | – | – | – |"
    )
    page = render_report(load_runs([runs / "multi", runs / "cv"]))
    assert "<th>oracle PDMS</th>" in page and f"<td>{100 * modes['oracle_pdms']:.1f}</td>" in page
    assert "oracle PDMS" not in render_report(load_runs([runs / "cv"]))
