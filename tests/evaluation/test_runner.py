"""The evaluation runner on in-memory logs with an injected fake scorer: results files, aggregation,
failure isolation, determinism across workers, resume."""

from __future__ import annotations

import csv
import json

import pytest

from navsim_lite.errors import InputError
from navsim_lite.evaluation import EvaluationConfig, evaluate
from navsim_lite.evaluation.results import SCORE_COLUMNS, SUB_SCORES, read_scores_csv
from navsim_lite.evaluation.sources import LogsSource
from navsim_lite.registry import AgentSpec
from tests.evaluation.helpers import fake_scorer_factory
from tests.fixtures.roads import mapless_logs

NOISY = "tests.evaluation.helpers:NoisyAgent"


def _config(tmp_path, name="run", agent="constant_velocity", overrides=(), **kwargs) -> EvaluationConfig:
    defaults = dict(seed=0, chunk_size=4, progress=False)
    defaults.update(kwargs)
    return EvaluationConfig(
        agent=AgentSpec(agent, tuple(overrides)),
        source=LogsSource(mapless_logs(), split="test"),
        scorer_factory=fake_scorer_factory,
        out_dir=tmp_path / name,
        **defaults,
    )


def test_writes_navsim_columns_and_means_of_valid_tokens(tmp_path):
    summary = evaluate(_config(tmp_path))
    rows = read_scores_csv(tmp_path / "run" / "scores.csv")
    with open(tmp_path / "run" / "scores.csv") as handle:
        header = next(csv.reader(handle))
    assert header[: len(SCORE_COLUMNS)] == list(SCORE_COLUMNS)
    assert "ep_explanation" in header and header[-1] == "error"
    assert len(rows) == 28 and summary["num_scenes"] == 28
    failed = [r for r in rows if not r["valid"]]
    assert [r["token"] for r in failed] == ["log-1.0035"]
    assert "scoring failed: RuntimeError: no metric cache entry" in failed[0]["error"]
    assert summary["num_failed"] == 1
    valid = [r for r in rows if r["valid"]]
    assert summary["metrics"]["pdms"] == pytest.approx(sum(r["score"] for r in valid) / 27)
    for name in SUB_SCORES:
        assert summary["metrics"][name] == pytest.approx(sum(r[name] for r in valid) / 27)
    # constant velocity at 12.5 m/s reaches 50 m > 40 m: EP clipped to 1; standing still: EP 0
    by_token = {r["token"]: r for r in rows}
    assert by_token["log-3.0020"]["ego_progress"] == 1.0
    assert by_token["log-0.0020"]["ego_progress"] == 0.0
    written = json.loads((tmp_path / "run" / "summary.json").read_text())
    assert written["agent"] == "constant_velocity" and written["split"] == "test"
    assert written["scorer"] == {"profile": "fake", "version": "0"}
    assert written["agent_config"] == {"num_poses": 8, "interval_s": 0.5}
    assert set(written["durations"]) == {"wall_s", "agent_s", "scoring_s"}


def test_an_agent_failure_invalidates_only_its_token(tmp_path):
    evaluate(_config(tmp_path, agent=NOISY, overrides=[("fail_on", "log-2.0025")]))
    rows = {r["token"]: r for r in read_scores_csv(tmp_path / "run" / "scores.csv")}
    bad = rows["log-2.0025"]
    assert not bad["valid"] and bad["score"] is None
    assert bad["error"].startswith("agent failed: ValueError: cannot plan log-2.0025 (at helpers.py:")
    # the other tokens of the same batch were planned one by one and scored
    for token in ("log-2.0015", "log-2.0020", "log-2.0030"):
        assert rows[token]["valid"], token


def test_wrong_return_type_is_reported_per_token(tmp_path):
    summary = evaluate(_config(tmp_path, agent="tests.evaluation.helpers:WrongShapeAgent"))
    rows = read_scores_csv(tmp_path / "run" / "scores.csv")
    assert summary["num_failed"] == 28 and summary["metrics"]["pdms"] is None
    assert "compute_trajectory returned a ndarray, expected Trajectory" in rows[0]["error"]


def test_same_seed_is_bit_identical_for_one_and_two_workers(tmp_path):
    evaluate(_config(tmp_path, "one", agent=NOISY, seed=7, workers=1))
    evaluate(_config(tmp_path, "two", agent=NOISY, seed=7, workers=2))
    evaluate(_config(tmp_path, "other_seed", agent=NOISY, seed=8, workers=1))
    one = (tmp_path / "one" / "scores.csv").read_bytes()
    assert one == (tmp_path / "two" / "scores.csv").read_bytes()
    assert one != (tmp_path / "other_seed" / "scores.csv").read_bytes()
    # the noise really matters to the score (so the comparison above could fail)
    dac = [
        r["drivable_area_compliance"] for r in read_scores_csv(tmp_path / "one" / "scores.csv") if r["valid"]
    ]
    assert 0 < sum(dac) < len(dac)


class _Interrupt(Exception):
    pass


def test_resume_recomputes_nothing_finished_and_matches_an_uninterrupted_run(tmp_path):
    evaluate(_config(tmp_path, "full", agent=NOISY, seed=3))
    finished = []

    def die_after_three(result):
        finished.append(result.index)
        if len(finished) == 3:
            raise _Interrupt

    with pytest.raises(_Interrupt):
        evaluate(_config(tmp_path, "killed", agent=NOISY, seed=3), on_chunk=die_after_three)
    assert not (tmp_path / "killed" / "scores.csv").exists()
    with pytest.raises(InputError, match="pass --resume"):
        evaluate(_config(tmp_path, "killed", agent=NOISY, seed=3))
    with pytest.raises(InputError, match="seed differs"):
        evaluate(_config(tmp_path, "killed", agent=NOISY, seed=4, resume=True))
    recomputed = []
    summary = evaluate(
        _config(tmp_path, "killed", agent=NOISY, seed=3, resume=True),
        on_chunk=lambda r: recomputed.append(r.index),
    )
    assert sorted(recomputed) == sorted(set(range(7)) - set(finished))
    assert summary["resumed_chunks"] == 3
    assert (tmp_path / "killed" / "scores.csv").read_bytes() == (
        tmp_path / "full" / "scores.csv"
    ).read_bytes()


def test_bad_override_names_the_key(tmp_path):
    with pytest.raises(InputError, match=r"--set num_poses=eight: expected an integer"):
        evaluate(_config(tmp_path, overrides=[("num_poses", "eight")]))
