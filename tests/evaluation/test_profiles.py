"""``eval --profile``: navsim-v2 scores EPDMS on the bundled scenes (TLC from the logged lights, HC from the
logged past, the human penalty filter), with NAVSIM v2's columns in scores.csv and summary.json; and the
lines eval ends with."""

from __future__ import annotations

import json

import numpy as np
import pytest

from navsim_lite.cache.metric_cache import MetricCache, build_entry
from navsim_lite.cli import main
from navsim_lite.errors import InputError
from navsim_lite.evaluation.results import V2_SCORE_COLUMNS, V2_SUB_SCORES, read_scores_csv
from navsim_lite.io import SceneSet
from navsim_lite.leaderboard import load_runs
from navsim_lite.metrics.epdms import WEIGHTS

RED_LIGHT_TOKEN = "town-mini-0-00000.0120"  # the ego waits at an on-route red light over 0..5 s


def _eval(scenes, cache, out, *args) -> int:
    return main(
        ["eval", "--scenes", str(scenes), "--split", "mini", "--cache", str(cache), "--out", str(out),
         "--no-progress", *args]
    )  # fmt: skip


@pytest.fixture(scope="module")
def v2_run(bundled_scenes, bundled_metric_cache, tmp_path_factory):
    out = tmp_path_factory.mktemp("runs") / "v2"
    args = ("--agent", "constant_velocity", "--profile", "navsim-v2", "--limit", "8")
    assert _eval(bundled_scenes, bundled_metric_cache, out, *args) == 0
    return out


def test_v2_run_has_navsim_v2_columns_and_epdms(v2_run):
    rows = read_scores_csv(v2_run / "scores.csv")
    header = (v2_run / "scores.csv").read_text().splitlines()[0].split(",")
    assert tuple(header[: len(V2_SCORE_COLUMNS)]) == V2_SCORE_COLUMNS and "comfort" not in header
    summary = json.loads((v2_run / "summary.json").read_text())
    assert set(summary["metrics"]) == {*V2_SUB_SCORES, "epdms"}
    assert summary["scorer"]["profile"] == "navsim-v2" and summary["split"] == "mini"
    valid = [r for r in rows if r["valid"]]
    assert len(rows) == 8 and valid
    assert summary["metrics"]["epdms"] == pytest.approx(np.mean([r["score"] for r in valid]))
    for row in valid:
        # EC needs the previous frame's plan: one-stage eval leaves it empty and drops its weight (14, not 16)
        assert row["extended_comfort"] is None
        product = np.prod([row[k] for k in V2_SUB_SCORES[:4]])
        weighted = sum(w * row[k] for k, w in WEIGHTS.items() if k != "extended_comfort")
        assert row["score"] == pytest.approx(product * weighted / 14.0)
    assert summary["metrics"]["extended_comfort"] is None
    # PDMS tables and leaderboards do not take an EPDMS run as if its score were PDMS
    with pytest.raises(InputError, match=r"scored with --profile navsim-v2 \(EPDMS\)"):
        load_runs([v2_run])


def test_v2_scores_red_lights_and_the_logged_past(bundled_scenes, tmp_path):
    scene = SceneSet(bundled_scenes).scene(RED_LIGHT_TOKEN)
    entry = build_entry(scene)
    cache = MetricCache(tmp_path, SceneSet(bundled_scenes))
    cache.put(entry)  # before scoring, which attaches derived indexes to the scene
    assert len(entry.scoring_scene.red_light_lane_ids) == 51 and any(entry.scoring_scene.red_light_lane_ids)
    assert entry.scoring_scene.human_history.states.shape == (14, 11)
    rush = np.zeros((8, 3))
    rush[:, 0] = 6.0 * np.arange(1, 9)  # 12 m/s straight on, from a standstill at the light
    run_red = entry.score(rush, 0.5, version="v2")
    assert run_red.traffic_light_compliance[0] == 0.0 and run_red.score[0] == 0.0
    assert any("entered a red light" in e.message for e in run_red.explanations[0])
    assert run_red.history_comfort[0] == 0.0  # a jump from standing to 12 m/s after the logged past
    waits = entry.score(scene.future_trajectory(8, 0.5), 0.5, version="v2")
    assert waits.traffic_light_compliance[0] == 1.0 and waits.history_comfort[0] == 1.0
    # the cache stores what v2 reads and gives it back
    again = cache.get(RED_LIGHT_TOKEN).scoring_scene
    assert again.red_light_lane_ids == entry.scoring_scene.red_light_lane_ids
    assert np.array_equal(again.human_history.states, entry.scoring_scene.human_history.states)


def test_eval_ends_with_scores_split_tokens_and_files(bundled_scenes, bundled_metric_cache, tmp_path, capsys):
    out = tmp_path / "cv"
    assert (
        _eval(bundled_scenes, bundled_metric_cache, out, "--agent", "constant_velocity", "--limit", "3") == 0
    )
    lines = capsys.readouterr().out.strip().splitlines()[-5:]
    summary = json.loads((out / "summary.json").read_text())
    assert lines[0] == (
        f"constant_velocity: PDMS {summary['metrics']['pdms']:.4f} on the first 3 tokens of split mini of "
        f"{bundled_scenes}: 3 of 3 tokens scored"
    )
    assert lines[1].split()[::2] == ["NC", "DAC", "DDC", "TTC", "EP", "C"]
    assert lines[2].split() == ["scores.csv", str(out / "scores.csv")]
    assert lines[3].split() == ["summary.json", str(out / "summary.json")]
    assert lines[4].split() == ["report", str(out / "report" / "index.html")]  # the run's own site


def test_unknown_profile_is_one_line(bundled_scenes, tmp_path, capsys):
    assert (
        _eval(bundled_scenes, tmp_path, tmp_path / "x", "--agent", "constant_velocity", "--profile", "v3")
        == 1
    )
    assert capsys.readouterr().err.strip() == (
        "error: --profile 'v3': expected one of navsim-v1.1, corrected, navsim-v2"
    )
    assert not (tmp_path / "x").exists()
