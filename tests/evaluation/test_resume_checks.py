"""What a resume must share with the run it continues: the scorer (profile, version) is in the manifest,
part files are checked against their chunk, and the same folder named another way is the same source
(issue 18 items 3 and 11)."""

from __future__ import annotations

import json
import os
from dataclasses import dataclass

import pytest

from navsim_lite.errors import InputError
from navsim_lite.evaluation import EvaluationConfig, evaluate
from navsim_lite.evaluation.scoring import default_scorer_factory
from navsim_lite.evaluation.sources import LogsSource, SceneDirSource
from navsim_lite.registry import AgentSpec
from tests.evaluation.helpers import FakeScorer, fake_scorer_factory
from tests.fixtures.roads import mapless_logs


class OtherProfileScorer(FakeScorer):
    profile = "fake-corrected"


@dataclass(frozen=True)
class _Factory:
    scorer: type

    def __call__(self):
        return self.scorer()


def _config(out, scorer_factory=fake_scorer_factory, resume=False, source=None):
    return EvaluationConfig(
        AgentSpec("constant_velocity"),
        source or LogsSource(mapless_logs()),
        scorer_factory,
        out,
        chunk_size=4,
        progress=False,
        resume=resume,
    )


def test_resume_with_another_scorer_profile_is_refused(tmp_path):
    evaluate(_config(tmp_path / "run"))
    with pytest.raises(InputError, match="scorer differs from the interrupted run"):
        evaluate(_config(tmp_path / "run", _Factory(OtherProfileScorer), resume=True))


def test_a_forged_part_file_is_refused_on_resume(tmp_path):
    out = tmp_path / "run"
    evaluate(_config(out))
    part = out / "parts" / "chunk-000002.json"
    payload = json.loads(part.read_text())
    part.write_text(json.dumps({**payload, "rows": []}))  # 0 rows: would shrink num_scenes
    with pytest.raises(
        InputError, match=r"chunk-000002.json: holds rows for \[\], expected the chunk's tokens"
    ):
        evaluate(_config(out, resume=True))
    part.write_text(json.dumps({**payload, "scorer": {"profile": "other", "version": "0"}}))
    with pytest.raises(InputError, match="was scored by"):
        evaluate(_config(out, resume=True))
    part.write_text("[1, 2]")
    with pytest.raises(InputError, match="holds a JSON list, expected an object"):
        evaluate(_config(out, resume=True))


def test_a_resume_may_name_the_scene_folder_relative_or_absolute(
    tmp_path, scene_dir, metric_cache_dir, monkeypatch
):
    out = tmp_path / "run"
    factory = default_scorer_factory(SceneDirSource(scene_dir), metric_cache_dir)
    evaluate(_config(out, factory, source=SceneDirSource(scene_dir, "test")))
    (out / "summary.json").unlink()
    monkeypatch.chdir(scene_dir.parent)
    relative = SceneDirSource(os.path.relpath(scene_dir), "test")
    summary = evaluate(_config(out, factory, resume=True, source=relative))
    assert summary["resumed_chunks"] == 3
