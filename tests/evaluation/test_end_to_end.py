"""``navsim-lite eval`` with the real metric cache and scorer on .mcap logs: the run folder's files,
NAVSIM's aggregation and the baselines' expected behaviour (workers and resume: test_runner.py)."""

from __future__ import annotations

import json

import pytest

from navsim_lite.cli import main
from navsim_lite.evaluation.results import SUB_SCORES, read_scores_csv


def _eval(scene_dir, cache, out, *args) -> int:
    return main(
        ["eval", "--scenes", str(scene_dir), "--cache", str(cache), "--out", str(out), "--no-progress", *args]
    )


@pytest.fixture(scope="module")
def human_run(scene_dir, metric_cache_dir, tmp_path_factory):
    out = tmp_path_factory.mktemp("runs") / "human"
    assert _eval(scene_dir, metric_cache_dir, out, "--agent", "human", "--split", "test") == 0
    return out


def test_human_run_folder(human_run):
    rows = read_scores_csv(human_run / "scores.csv")
    summary = json.loads((human_run / "summary.json").read_text())
    assert len(rows) == summary["num_scenes"] == 10  # road-a and road-b, 5 tokens each
    assert {r["token"].rpartition(".")[0] for r in rows} == {"road-a", "road-b"}
    valid = [r for r in rows if r["valid"]]
    assert summary["num_failed"] == 10 - len(valid)
    assert summary["metrics"]["pdms"] == pytest.approx(sum(r["score"] for r in valid) / len(valid))
    for name in SUB_SCORES:
        assert summary["metrics"][name] == pytest.approx(sum(r[name] for r in valid) / len(valid))
    assert summary["scorer"]["profile"] == "navsim-v1.1" and summary["scorer"]["version"]
    assert summary["agent"] == "human" and summary["split"] == "test"
    # which scenes, exactly: the tokens and their logs' content (train.json's digest), and which release
    from navsim_lite import __version__
    from navsim_lite.evaluation.sources import SceneDirSource
    from navsim_lite.io.fingerprint import split_fingerprint

    tokens = [r["token"] for r in rows]
    assert summary["split_fingerprint"] == split_fingerprint(
        SceneDirSource(summary["scenes"], "test"), tokens
    )
    assert summary["package_version"] == __version__
    # every score below 1 comes with the scorer's explanation
    assert all(r["explanation"] for r in valid if r["score"] < 1.0)
    assert any(r["explanation"] and "ego_progress" in r["explanation"] for r in valid)
    # the human's own future never leaves the road it was logged on
    assert all(r["drivable_area_compliance"] == 1.0 for r in valid)


def test_eval_writes_its_own_report(human_run):
    """The one-run site: its table, a few token pages with the scene's picture and the scorer's words."""
    index = (human_run / "report" / "index.html").read_text()
    assert index.count('<tr data-rank="') == 1 and ">human</a>" in index
    token_pages = sorted((human_run / "report" / "tokens").glob("*.html"))
    assert 1 <= len(token_pages) <= 3
    assert all(page.with_suffix(".png").is_file() for page in token_pages)
    assert not any("scene not available" in page.read_text() for page in token_pages)  # drawn on the map


def test_eval_without_its_report(scene_dir, metric_cache_dir, tmp_path, capsys):
    """(The printed report line: tests/evaluation/test_profiles.py.)"""
    args = ("--agent", "human", "--limit", "1", "--no-report")
    assert _eval(scene_dir, metric_cache_dir, tmp_path / "b", *args) == 0
    assert "report       " not in capsys.readouterr().out and not (tmp_path / "b" / "report").exists()


def test_pdm_closed_makes_full_progress_against_itself(scene_dir, metric_cache_dir, human_run, tmp_path):
    assert _eval(scene_dir, metric_cache_dir, tmp_path / "pdm", "--agent", "pdm_closed") == 0
    rows = read_scores_csv(tmp_path / "pdm" / "scores.csv")
    unpenalised = [
        r for r in rows if r["valid"] and r["no_at_fault_collisions"] * r["drivable_area_compliance"] == 1
    ]
    # EP is normalised by PDM-Closed's own progress: the agent (8 poses at 0.5 s) is nearly that reference
    assert unpenalised and all(r["ego_progress"] > 0.99 for r in unpenalised)
