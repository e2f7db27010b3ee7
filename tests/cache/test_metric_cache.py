import copy
import hashlib
import json
from pathlib import Path

import numpy as np
import pytest

import navsim_lite.cache.metric_cache as metric_cache
from navsim_lite.cache.metric_cache import MetricCache, build_cache
from navsim_lite.cache.store import load_record, read_meta, save_record
from navsim_lite.cli import main
from navsim_lite.io import SceneSet, write_log
from tests.fixtures.cpu import frozen_logs_reproduce
from tests.fixtures.roads import block_road_log


class _Scenes:
    def __init__(self, log):
        self.log = log

    def scene(self, token):
        return self.log.scene(token)


def _count_builds(monkeypatch):
    calls = []
    real = metric_cache.build_entry

    def counting(scene, profile="navsim-v1.1"):
        calls.append(scene.token)
        return real(scene, profile)

    monkeypatch.setattr(metric_cache, "build_entry", counting)
    return calls


def test_entries_are_built_once_then_loaded(tmp_path, monkeypatch):
    calls = _count_builds(monkeypatch)
    log = block_road_log(objects=[dict(x=50.0, y=0.0, speed=4.0)])
    token = log.tokens()[0]
    first = MetricCache(tmp_path, _Scenes(log)).get(token)
    again = MetricCache(tmp_path, _Scenes(log)).get(token)
    assert calls == [token]
    np.testing.assert_array_equal(first.reference_poses, again.reference_poses)
    plan = log.scene(token).future_trajectory()
    np.testing.assert_array_equal(first.score(plan).score, again.score(plan).score)
    assert 0.0 <= float(again.score(plan).score[0]) <= 1.0


def test_a_changed_scene_or_scorer_rebuilds(tmp_path, monkeypatch):
    calls = _count_builds(monkeypatch)
    log = block_road_log(objects=[dict(x=50.0, y=0.0, speed=4.0)])
    token = log.tokens()[0]
    cache = MetricCache(tmp_path, _Scenes(log))
    cache.get(token)
    log.tracks.x[20, 0] += 0.5
    cache.get(token)
    monkeypatch.setattr(metric_cache, "_CODE_VERSION", "another scorer")
    cache.get(token)
    cache.get(token)
    assert calls == [token, token, token]


def _scene_set(root, num_logs=2, objects=lambda k: [dict(x=60.0, y=0.0, speed=3.0)]):
    """``num_logs`` block-road logs (ego speed 6 + k m/s, ``objects(k)`` beside it) as split test."""
    scene_set = SceneSet.create(root)
    tokens = []
    for k in range(num_logs):
        log = block_road_log(ego_speed=6.0 + k, objects=objects(k), name=f"straight-{k:03d}")
        write_log(log, root / f"{log.name}.mcap")
        scene_set.add_log(log.name, f"{log.name}.mcap")
        tokens += log.tokens()
    scene_set.set_split("test", tokens)
    scene_set.write_index()
    return tokens


def test_build_is_parallel_deterministic_and_resumable(tmp_path):
    tokens = _scene_set(tmp_path / "scenes")
    one = build_cache(tmp_path / "one", tmp_path / "scenes", tokens, workers=1)
    two = build_cache(tmp_path / "two", tmp_path / "scenes", tokens, workers=2)
    assert (one.built, two.built, one.failed) == (len(tokens), len(tokens), {})
    files = sorted(p.relative_to(tmp_path / "one") for p in (tmp_path / "one").rglob("*.npz"))
    assert len(files) == len(tokens)
    for rel in files:
        assert (tmp_path / "one" / rel).read_bytes() == (tmp_path / "two" / rel).read_bytes()
    (tmp_path / "one" / files[0]).unlink()
    resumed = build_cache(tmp_path / "one", tmp_path / "scenes", tokens, workers=1)
    assert (resumed.built, resumed.reused) == (1, len(tokens) - 1)


def test_cli_build_and_filter(tmp_path, capsys, monkeypatch):
    monkeypatch.setenv("NAVSIM_LITE_CACHE", str(tmp_path / "user-cache"))
    tokens = _scene_set(tmp_path, num_logs=1)
    assert main(["cache", "build", "--scenes", str(tmp_path), "--split", "test"]) == 0
    assert f"{len(tokens)} built" in capsys.readouterr().out
    assert main(["scenes", "filter", "--scenes", str(tmp_path), "--split", "test"]) == 0
    out = capsys.readouterr().out
    assert "removed" in out and "test_unfiltered" in out
    scene_set = SceneSet(tmp_path)
    assert scene_set.tokens("test_unfiltered") == tokens
    assert set(scene_set.tokens("test")) <= set(tokens)
    assert (tmp_path / "filters" / "test.json").is_file()
    assert len(list((tmp_path / "user-cache" / "metric_cache").rglob("*.npz"))) == len(tokens)
    # Running again filters the unfiltered split, not the already filtered one.
    kept = scene_set.tokens("test")
    assert main(["scenes", "filter", "--scenes", str(tmp_path), "--split", "test", "--workers", "2"]) == 0
    assert SceneSet(tmp_path).tokens("test") == kept


def test_filter_is_the_same_for_any_worker_count(tmp_path, monkeypatch):
    """Logs finish in any order over the workers; the kept split, its order and the report do not change."""
    monkeypatch.setenv("NAVSIM_LITE_CACHE", str(tmp_path / "user-cache"))

    def objects(k):  # the human runs into a stopped car in log 1: removed by the human rule there
        return [dict(x=60.0, y=0.0, speed=3.0)] if k != 1 else [dict(x=30.0, y=0.0, speed=0.0)]

    outputs = []
    for workers in (1, 2, 3):
        root = tmp_path / f"scenes-{workers}"
        tokens = _scene_set(root, num_logs=3, objects=objects)
        args = ["scenes", "filter", "--scenes", str(root), "--split", "test", "--workers", str(workers)]
        assert main([*args, "--cache", str(tmp_path / f"cache-{workers}")]) == 0
        scene_set = SceneSet(root)
        report = (root / "filters" / "test.json").read_text()
        outputs.append((scene_set.tokens("test"), scene_set.tokens("test_unfiltered"), report))
    assert outputs[0][1] == tokens
    removed = json.loads(outputs[0][2])["removed"]
    assert removed["human"] > 0 and removed["constant_velocity"] > 0  # verdicts differ between the logs
    assert outputs[1] == outputs[0] and outputs[2] == outputs[0]


@frozen_logs_reproduce
def test_references_on_the_bundled_scenes_are_unchanged(bundled_scenes):
    """PDM-Closed's reference of every token of the bundled first mini log, bit for bit as before the
    leading-agent search was compiled (digests computed with commit 52be905's numpy search): speed work on
    the planner must not move one pose."""
    from navsim_lite.io.fingerprint import log_content_digest
    from navsim_lite.scenes.default import DEFAULT_SPLIT

    expected = json.loads((Path(__file__).parent / "mini_reference_digests.json").read_text())
    scene_set = SceneSet(bundled_scenes)
    # the same scenes first (another SUMO or numpy build generates other towns: nothing to compare then)
    logs = {name: log_content_digest(scene_set.log_path(name)) for name in expected["log_content_digest"]}
    assert logs == expected["log_content_digest"]
    found = {}
    for token in scene_set.tokens(DEFAULT_SPLIT):
        poses = np.ascontiguousarray(metric_cache.build_entry(scene_set.scene(token)).reference_poses)
        header = f"{poses.dtype} {poses.shape}".encode()
        found[token] = hashlib.blake2b(header + poses.tobytes(), digest_size=8).hexdigest()
    assert found == expected["reference_poses"]


def test_cli_errors_are_one_line(tmp_path, capsys):
    _scene_set(tmp_path, num_logs=1)
    assert main(["cache", "build", "--scenes", str(tmp_path), "--split", "nope"]) == 1
    assert "no split 'nope'" in capsys.readouterr().err
    with pytest.raises(Exception, match="unknown scorer profile"):
        MetricCache(tmp_path, None, profile="v9")


def _all_columns(result) -> dict:
    return {name: np.asarray(value) for name, value in vars(result).items() if isinstance(value, np.ndarray)}


def test_an_entrys_stored_structures_score_as_rebuilt_ones(tmp_path):
    from navsim_lite.scoring import score_plans
    from navsim_lite.scoring.pack import pack_structures

    log = block_road_log(objects=[dict(x=30.0, y=0.0, speed=2.0), dict(x=20.0, y=3.5, speed=9.0)])
    token = log.tokens()[0]
    built = MetricCache(tmp_path, _Scenes(log)).get(token)
    fresh = copy.deepcopy(built.scoring_scene)  # no cached structures: scoring rebuilds them
    loaded = MetricCache(tmp_path, _Scenes(log)).get(token)
    for cached in ("_scoring_map", "_scoring_objects"):  # the map part and the object summaries
        assert hasattr(loaded.scoring_scene, cached) and not hasattr(fresh, cached)
    stored, rebuilt = pack_structures(loaded.scoring_scene), pack_structures(copy.deepcopy(fresh))
    assert list(stored) == list(rebuilt)
    for name in stored:
        assert (
            stored[name].dtype == rebuilt[name].dtype and stored[name].tobytes() == rebuilt[name].tobytes()
        ), name
    plans = np.stack([log.scene(token).future_trajectory(), np.zeros((8, 3))])
    plans[1, :, 0] = np.linspace(1.0, 60.0, 8)  # straight through the slower object: a collision
    ours = score_plans(loaded.scoring_scene, plans, 0.5, loaded.reference_poses)
    theirs = score_plans(fresh, plans, 0.5, built.reference_poses)
    assert ours.no_at_fault_collisions.tolist() != [1.0, 1.0]  # the comparison covers a failing term
    for name, value in _all_columns(theirs).items():
        assert np.array_equal(_all_columns(ours)[name], value, equal_nan=True), name
    assert ours.explanations == theirs.explanations
    edges = [scene._scoring_map["polygons"].edges for scene in (loaded.scoring_scene, fresh)]  # not stored
    assert edges[0].tobytes() == edges[1].tobytes() and len(edges[0]) > 0


def test_an_entry_of_the_old_format_is_rebuilt_and_says_so(tmp_path, monkeypatch, capsys):
    log = block_road_log(objects=[dict(x=50.0, y=0.0, speed=4.0)])
    token = log.tokens()[0]
    cache = MetricCache(tmp_path, _Scenes(log))
    entry = cache.get(token)
    record, meta = load_record(cache.path(token))
    del record["structures"]  # as format 1 wrote it
    save_record(cache.path(token), record, {**meta, "format": "navsim-lite-metric-cache/1"})
    calls = _count_builds(monkeypatch)
    monkeypatch.setattr(metric_cache, "_NOTED_ROOTS", set())
    with pytest.raises(metric_cache.OldFormatError, match="format 'navsim-lite-metric-cache/1'"):
        metric_cache.load_entry(cache.path(token))
    again = cache.get(token)
    cache.get(token)
    assert calls == [token]  # rebuilt once, then loaded
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "navsim-lite-metric-cache/1" in err and "rebuilding" in err
    np.testing.assert_array_equal(again.reference_poses, entry.reference_poses)
    assert read_meta(cache.path(token))["format"] == metric_cache.FORMAT
