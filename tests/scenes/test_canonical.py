"""The canonical splits: the shipped manifests reproduce on this machine, first use generates and checks a
split once, a split that differs is labelled custom, and eval without --scenes scores the canonical split."""

from __future__ import annotations

import dataclasses
import json
import shutil

import pytest

from navsim_lite.cli import main
from navsim_lite.io import SceneSet
from navsim_lite.io.fingerprint import log_content_digest
from navsim_lite.scenes import canonical
from navsim_lite.scenes.splits import generate_split
from navsim_lite.scenes.synthetic.version import GENERATOR_VERSION
from tests.fixtures.cpu import frozen_logs_reproduce

REPRODUCED_LOGS = 2


@pytest.fixture(scope="module")
def first_test_logs(tmp_path_factory):
    """The first logs of the canonical test split, generated here from their seeds."""
    out = tmp_path_factory.mktemp("canonical-test")
    assert not [r.error for r in generate_split("test", out, num_logs=REPRODUCED_LOGS) if r.error]
    return out


def test_shipped_manifests_describe_this_generator():
    sizes = {}
    for split in canonical.CANONICAL_SPLITS:
        manifest = canonical.load_manifest(split)
        assert manifest.split == split and manifest.generator_version == GENERATOR_VERSION
        sizes[split] = len(manifest.tokens) if manifest.tokens is not None else 27 * len(manifest.logs)
    # navtest's counterpart holds >= 1,000 tokens, the filtered val >= 300, train >= 10,000
    assert sizes["test"] >= 1000 and sizes["val"] >= 300 and sizes["train"] >= 10_000


@frozen_logs_reproduce
def test_generated_logs_have_the_manifest_digests(first_test_logs):
    """What makes the canonical split reproducible: the pinned SUMO and this generator write logs whose
    content digests are the ones frozen into the package."""
    manifest = canonical.load_manifest("test")
    with SceneSet(first_test_logs) as scene_set:
        for name in scene_set.logs():
            assert log_content_digest(scene_set.log_path(name)) == manifest.logs[name], name


def _small_manifest(scenes_dir, tmp_path, **changes):
    """A manifest of the first test log with every third token, written where `load_manifest` looks (the
    module's MANIFEST_DIR is patched to tmp_path)."""
    with SceneSet(scenes_dir) as scene_set:
        tokens = scene_set.tokens("test")[:27:3]
    with SceneSet(scenes_dir) as scene_set:
        scene_set.set_split("test", tokens)
        scene_set.write_index()
    manifest = canonical.freeze_manifest(scenes_dir, "test")
    manifest = dataclasses.replace(manifest, tokens=tokens, **changes)
    canonical.write_manifest(manifest, tmp_path / "manifests" / "test.json")
    return manifest


@pytest.fixture
def small_canonical(first_test_logs, tmp_path, monkeypatch):
    scenes = tmp_path / "frozen"
    shutil.copytree(first_test_logs, scenes)
    monkeypatch.setattr(canonical, "MANIFEST_DIR", tmp_path / "manifests")
    monkeypatch.setenv("NAVSIM_LITE_CACHE", str(tmp_path / "cache"))
    return scenes


def _interrupted_first_use(scenes_dir):
    """A first use stopped after writing the log: the next one keeps it (and saves the tests a SUMO run)."""
    log = sorted((scenes_dir / "test").glob("*.mcap"))[0]
    kept = canonical.canonical_root() / "test" / log.name
    kept.parent.mkdir(parents=True)
    shutil.copy(log, kept)


def test_first_use_generates_the_split_once_and_checks_it(small_canonical, tmp_path, capsys):
    manifest = _small_manifest(small_canonical, tmp_path)
    root = canonical.canonical_scene_dir("test", workers=1)
    assert root == tmp_path / "cache" / f"canonical-v{GENERATOR_VERSION}"
    check = canonical.split_check(root, "test")
    assert check.canonical and check.fingerprint == manifest.fingerprint and not check.differing_logs
    with SceneSet(root) as scene_set:
        assert scene_set.tokens("test") == manifest.tokens
        assert len(scene_set.tokens("test_unfiltered")) == 27
    assert "first use of the canonical test split" in capsys.readouterr().err
    stamp = (root / "index.json").stat().st_mtime_ns
    assert canonical.canonical_scene_dir("test") == root
    assert (root / "index.json").stat().st_mtime_ns == stamp
    assert "first use" not in capsys.readouterr().err


def test_a_split_that_differs_is_custom_and_says_which_logs(small_canonical, tmp_path, capsys):
    real = _small_manifest(small_canonical, tmp_path)
    first = sorted(real.logs)[0]
    _small_manifest(small_canonical, tmp_path, logs={**real.logs, first: "0" * 32})
    _interrupted_first_use(small_canonical)
    root = canonical.canonical_scene_dir("test", workers=1)
    check = canonical.split_check(root, "test")
    assert not check.canonical and check.differing_logs == [first]
    err = capsys.readouterr().err
    assert "custom, not canonical" in err and first in err and "SUMO" in err


def test_eval_without_scenes_scores_the_canonical_split(small_canonical, tmp_path, capsys):
    manifest = _small_manifest(small_canonical, tmp_path)
    _interrupted_first_use(small_canonical)
    out = tmp_path / "run"
    assert main(["eval", "--agent", "constant_velocity", "--out", str(out), "--no-progress"]) == 0
    printed = capsys.readouterr().out
    summary = json.loads((out / "summary.json").read_text())
    assert summary["split"] == "test" and summary["num_scenes"] == len(manifest.tokens)
    assert summary["split_fingerprint"] == manifest.fingerprint and summary["split_canonical"] is True
    assert "split test (canonical)" in printed
    # the same tokens read from another folder are the canonical split too; other tokens are not
    assert canonical.is_canonical("test", manifest.fingerprint)
    assert not canonical.is_canonical("test", "0" * 32) and not canonical.is_canonical(
        "mini", manifest.fingerprint
    )


def test_a_canonical_split_without_manifest_or_unknown_is_refused(tmp_path, monkeypatch, capsys):
    monkeypatch.setattr(canonical, "MANIFEST_DIR", tmp_path / "none")
    monkeypatch.setenv("NAVSIM_LITE_CACHE", str(tmp_path / "cache"))
    assert main(["eval", "--agent", "constant_velocity", "--out", str(tmp_path / "r")]) == 1
    assert "no manifest of the canonical test split" in capsys.readouterr().err
    assert (
        main(["eval", "--agent", "constant_velocity", "--split", "holiday", "--out", str(tmp_path / "r")])
        == 1
    )
    err = capsys.readouterr().err
    assert (
        err.count("\n") == 1 and "--split 'holiday': the built-in scenes have train, val, test, mini" in err
    )


def test_training_without_scenes_validates_on_the_canonical_val_split():
    """`navsim-lite train` without --scenes: the canonical train split, validated on the canonical val
    split (resolved lazily: nothing is generated until the tokens are read)."""
    from navsim_lite.cli.evaluate import _val_source
    from navsim_lite.evaluation.sources import SceneDirSource

    val = _val_source(None, SceneDirSource(None, "train"), None)
    assert val.root is None and val.split == "val"
