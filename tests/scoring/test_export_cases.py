"""``scenes export-cases``: a run's scenes and plans written as parity cases score, through ``score-cases``,
exactly what eval scored (bundled mini scenes, a few tokens, a constant-velocity run and a PDM-Closed one
whose plans differ)."""

from __future__ import annotations

import csv
import json

import pytest

from navsim_lite.cli import main
from navsim_lite.scoring import V1_COLUMNS

TOKENS = 3


@pytest.mark.parametrize("agent", ["constant_velocity", "pdm_closed"])
def test_exported_cases_score_what_eval_scored(agent, bundled_scenes, bundled_metric_cache, tmp_path, capsys):
    run = tmp_path / "run"
    common = ["--scenes", str(bundled_scenes), "--cache", str(bundled_metric_cache)]
    assert main(["eval", "--agent", agent, *common, "--split", "mini", "--limit", str(TOKENS), "--out", str(run),
                 "--no-report", "--no-progress"]) == 0  # fmt: skip
    eval_rows = {row["token"]: row for row in csv.DictReader((run / "scores.csv").open())}
    assert len(eval_rows) == TOKENS
    cases = tmp_path / "cases"
    assert main(["scenes", "export-cases", *eval_rows, "--plans", str(run), "--out", str(cases),
                 "--cache", str(bundled_metric_cache)]) == 0  # fmt: skip
    assert sorted(p.stem for p in cases.glob("*.json")) == sorted(eval_rows)
    scored = tmp_path / "scored.jsonl"
    assert main(["score-cases", str(cases), "--out", str(scored)]) == 0
    records = [json.loads(line) for line in scored.read_text().splitlines()]
    assert len(records) == TOKENS
    for record in records:
        expected = eval_rows[record["case"]]
        for name in V1_COLUMNS:
            assert record["agent"][name] == float(expected[name]), (record["case"], name)
    capsys.readouterr()


def test_export_names_a_missing_plan(bundled_scenes, tmp_path, capsys):
    run = tmp_path / "run"
    run.mkdir()
    (run / "run.json").write_text(
        json.dumps({"scorer": {"profile": "navsim-v1.1"}, "source": {"scenes": str(bundled_scenes)}})
    )
    assert (
        main(["scenes", "export-cases", "nope.0001", "--plans", str(run), "--out", str(tmp_path / "o")]) == 1
    )
    err = capsys.readouterr().err
    assert "plans.npz" in err and "nope.0001" in err and "\n" not in err.strip()


def test_every_parity_case_survives_export_and_scores_the_same(shared_dir):
    """Scene -> case -> scene is exact on the official cases (holes, static objects, 2 Hz annotations
    interpolated to 10 Hz observations, UTM frames): the re-exported case scores what the original does."""
    from navsim_lite.scoring import ScoringScene, case_from_scene, score_case

    files = sorted(
        p for p in (shared_dir / "parity" / "cases").glob("*.json") if not p.name.endswith(".out.json")
    )
    assert files
    for path in files:
        case = json.loads(path.read_text())
        scene = ScoringScene.from_case(case, path.name)
        exported = case_from_scene(
            scene, case["agent_trajectory"]["poses"], case["agent_trajectory"].get("interval_length", 0.5),
            case["pdm_closed_trajectory"]["poses"], case["pdm_closed_trajectory"].get("interval_length", 0.1),
        )  # fmt: skip
        exported = json.loads(json.dumps(exported))  # through JSON, as the command writes it
        original, again = score_case(case, path.name), score_case(exported, path.name)
        assert again["agent"] == original["agent"], path.name
        assert again["simulated_states"] == original["simulated_states"], path.name
