"""Scene folders as token sources: every token, or a split's tokens where the folder has an index."""

from __future__ import annotations

import pickle

import pytest

from navsim_lite.errors import InputError
from navsim_lite.evaluation.sources import SceneDirSource
from tests.fixtures.roads import write_scene_dir


def test_split_narrows_the_tokens(scene_dir):
    test = SceneDirSource(scene_dir, "test").tokens()
    train = SceneDirSource(scene_dir, "train").tokens()
    assert test and train and not set(test) & set(train)
    assert {t.rpartition(".")[0] for t in test} == {"road-a", "road-b"}
    assert test == sorted(test)


def test_folder_without_index_gives_every_token_and_refuses_a_split(scene_dir, tmp_path):
    for path in scene_dir.glob("*.mcap"):
        (tmp_path / path.name).symlink_to(path)
    source = SceneDirSource(tmp_path)
    assert len(source.tokens()) == len(SceneDirSource(scene_dir, "test").tokens()) + len(
        SceneDirSource(scene_dir, "train").tokens()
    )
    assert source.describe()["split"] is None
    assert source.token_selection() == "every token (the folder has no split index)"
    # asking for a split the folder cannot narrow to must not silently score every token
    with pytest.raises(InputError, match=rf"--split 'test': {tmp_path} has no split index"):
        SceneDirSource(tmp_path, "test").tokens()


def test_folder_without_the_default_split_asks_for_one(tmp_path):
    folder = write_scene_dir(tmp_path, splits=("val", "val", "train"))
    with pytest.raises(InputError, match=r"has no 'test' split: choose one of train, val with --split"):
        SceneDirSource(folder).tokens()
    assert SceneDirSource(folder, "train").token_selection() == "split train"


def test_unknown_split_and_missing_folder_are_named(scene_dir, tmp_path):
    with pytest.raises(InputError, match="--split 'val'.*has splits test, train"):
        SceneDirSource(scene_dir, "val").tokens()
    with pytest.raises(InputError, match="no such folder"):
        SceneDirSource(tmp_path / "missing").tokens()


def test_source_pickles_without_its_open_files(scene_dir):
    source = SceneDirSource(scene_dir, "test")
    token = source.tokens()[0]
    copy = pickle.loads(pickle.dumps(source))
    assert copy.scene(token).token == token
    assert copy.agent_input(token).token == token


def test_split_defaults_to_test(scene_dir):
    assert SceneDirSource(scene_dir).tokens() == SceneDirSource(scene_dir, "test").tokens()
    assert SceneDirSource(scene_dir).describe()["split"] == "test"
