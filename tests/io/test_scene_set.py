"""`SceneSet`: an index of logs and split tokens, or a bare directory of logs."""

from __future__ import annotations

import json

import pytest

from navsim_lite.errors import InputError, SceneLogError
from navsim_lite.io import SceneSet, write_log
from navsim_lite.io.scene_set import INDEX_FORMAT
from tests.fixtures.roads import assert_same, junction_road_log


@pytest.fixture(scope="module")
def two_logs():
    return [junction_road_log("town-000001", seed=1), junction_road_log("town-000002", num_ticks=80, seed=2)]


@pytest.fixture
def indexed_set(two_logs, tmp_path):
    root = tmp_path / "scenes"
    scene_set = SceneSet.create(root)
    for log in two_logs:
        path = write_log(log, root / "train" / f"{log.name}.mcap")
        scene_set.add_log(log.name, path.relative_to(root))
    scene_set.set_split("train", two_logs[0].tokens()[:3] + two_logs[1].tokens()[:1])
    scene_set.set_split("val", two_logs[1].tokens()[1:])
    scene_set.write_index()
    return root


def test_index_round_trip(two_logs, indexed_set):
    scene_set = SceneSet(indexed_set)
    first, second = two_logs
    assert scene_set.logs() == ["town-000001", "town-000002"]
    assert scene_set.log_path("town-000002") == indexed_set / "train" / "town-000002.mcap"
    assert scene_set.splits() == ["train", "val"]
    assert scene_set.tokens("train") == first.tokens()[:3] + second.tokens()[:1]
    assert scene_set.tokens("val") == second.tokens()[1:]
    assert scene_set.tokens() == first.tokens() + second.tokens()
    index = json.loads((indexed_set / "index.json").read_text())
    assert index["format"] == INDEX_FORMAT
    assert index["logs"] == {"town-000001": "train/town-000001.mcap", "town-000002": "train/town-000002.mcap"}


def test_scenes_and_agent_inputs_through_the_set(two_logs, indexed_set):
    with SceneSet(indexed_set) as scene_set:
        for log in two_logs:
            path = scene_set.log_path(log.name)
            for token in log.tokens():
                expected = log.scene(token)
                expected.log_path = str(path)
                scene = scene_set.scene(token)
                assert_same(expected, scene, token)
                assert_same(expected.agent_input(), scene_set.agent_input(token), token)


def test_open_logs_are_bounded(two_logs, indexed_set, monkeypatch):
    import navsim_lite.io.scene_set as scene_set_module

    monkeypatch.setattr(scene_set_module, "MAX_OPEN_LOGS", 1)
    scene_set = SceneSet(indexed_set)
    for token in [two_logs[0].tokens()[0], two_logs[1].tokens()[0], two_logs[0].tokens()[1]]:
        assert scene_set.scene(token).token == token
        assert list(scene_set._open) == [token.rsplit(".", 1)[0]]
    evicted = scene_set._open
    scene_set.close()
    assert not evicted


def test_index_is_written_atomically_and_deterministically(indexed_set):
    first = (indexed_set / "index.json").read_bytes()
    SceneSet(indexed_set).write_index()
    assert (indexed_set / "index.json").read_bytes() == first
    assert sorted(p.name for p in indexed_set.iterdir()) == ["index.json", "train"]


def test_directory_without_index(two_logs, tmp_path):
    for log in two_logs:
        write_log(log, tmp_path / "nested" / f"{log.name}.mcap")
    scene_set = SceneSet(tmp_path)
    assert scene_set.logs() == ["town-000001", "town-000002"]
    assert scene_set.splits() == []
    assert scene_set.tokens() == two_logs[0].tokens() + two_logs[1].tokens()
    assert_same(
        two_logs[1].scene(two_logs[1].tokens()[0]).tracks, scene_set.scene(two_logs[1].tokens()[0]).tracks
    )


def test_errors(two_logs, indexed_set, tmp_path):
    scene_set = SceneSet(indexed_set)
    with pytest.raises(InputError, match="no split 'test' \\(splits: train, val\\)"):
        scene_set.tokens("test")
    with pytest.raises(
        SceneLogError, match="token: 'town-000009.0015': log 'town-000009' is not in the scene set"
    ):
        scene_set.scene("town-000009.0015")
    with pytest.raises(
        SceneLogError, match="town-000001.mcap: token: 'town-000001.0016' is not a scene token"
    ):
        scene_set.scene("town-000001.0016")
    with pytest.raises(SceneLogError, match="logs: no log 'nope'"):
        scene_set.log_path("nope")
    with pytest.raises(SceneLogError, match="token: not a scene token"):
        scene_set.set_split("bad", ["garbage"])
    with pytest.raises(SceneLogError, match="metadata log_name: is 'town-000001', expected 'renamed'"):
        scene_set.add_log("renamed", "train/town-000001.mcap")
    outside = write_log(two_logs[0], tmp_path / "elsewhere.mcap")
    with pytest.raises(InputError, match="is not inside the scene set"):
        scene_set.add_log("town-000001", outside)
    with pytest.raises(SceneLogError, match="scene set: directory does not exist"):
        SceneSet(tmp_path / "missing")


@pytest.mark.parametrize(
    ("index", "where"),
    [
        ("{not json", "index: cannot be read as JSON"),
        ('{"format": "something-else", "logs": {}}', "format: 'something-else'"),
        (json.dumps({"format": INDEX_FORMAT, "logs": ["a"]}), "logs: must map log names"),
        (
            json.dumps({"format": INDEX_FORMAT, "logs": {"a": "../a.mcap"}}),
            "logs 'a': path '../a.mcap' is not inside",
        ),
        (
            json.dumps({"format": INDEX_FORMAT, "logs": {}, "splits": {"x": ["b.0015"]}}),
            "splits 'x': token 'b.0015'",
        ),
    ],
)
def test_bad_index(tmp_path, index, where):
    (tmp_path / "index.json").write_text(index)
    with pytest.raises(SceneLogError, match=f"index.json: {where}"):
        SceneSet(tmp_path)
