"""The feature cache: misses are built once and kept, a shard grows by the tokens it lacks, the version
keys the folder, a changed schema under the same version is refused, float16 storage changes no value,
any worker count gives the same arrays, and evaluation reads features from the cache with the same
scores as without it."""

from __future__ import annotations

import json

import numpy as np
import pytest

from navsim_lite.errors import InputError
from navsim_lite.evaluation.sources import SceneDirSource
from navsim_lite.training.feature_cache import MANIFEST_FILE, FeatureCache, default_feature_cache_dir, load
from tests.features.helpers import (
    SPLIT,
    CountingSpeed,
    CountingSpeedV2,
    HalvesTarget,
    RenamedKeySpeed,
    WiderSpeed,
    write_scene_dir,
)


@pytest.fixture(scope="module")
def source(tmp_path_factory):
    return SceneDirSource(write_scene_dir(tmp_path_factory.mktemp("scenes")), SPLIT)


@pytest.fixture()
def counting():
    CountingSpeed.calls = 0
    return CountingSpeed()


def expected_speed(source, token):
    velocity = source.agent_input(token).current.velocity
    return np.array([velocity[0], velocity[1], 0.1], dtype=np.float32)


def test_miss_then_hit(tmp_path, source, counting):
    tokens = source.tokens()
    shuffled = [tokens[i] for i in np.random.default_rng(0).permutation(len(tokens))]
    calls = []
    arrays = FeatureCache(tmp_path).load(
        [counting, HalvesTarget()], source, shuffled, on_token=lambda: calls.append(1)
    )
    assert CountingSpeed.calls == len(tokens) == len(calls)
    assert set(arrays) == {"speed", "halves", "flags"}
    assert arrays["speed"].dtype == np.float32 and arrays["speed"].shape == (len(tokens), 3)
    assert np.array_equal(arrays["speed"], np.stack([expected_speed(source, t) for t in shuffled]))
    assert [int(h) for h in arrays["halves"][:, 0] * 2] == [int(t.split(".")[-1]) for t in shuffled]

    calls = []
    again = load([counting, HalvesTarget()], source, shuffled, tmp_path, on_token=lambda: calls.append(1))
    assert CountingSpeed.calls == len(tokens)  # nothing computed twice
    assert len(calls) == len(tokens)
    assert all(np.array_equal(arrays[k], again[k]) for k in arrays)


def test_partial_shard_grows_by_the_missing_tokens(tmp_path, source, counting):
    log_tokens = [t for t in source.tokens() if t.startswith("road-a.")]
    cache = FeatureCache(tmp_path)
    cache.load([counting], source, log_tokens[1:2])
    calls = []
    cache.load([counting], source, log_tokens, on_token=lambda: calls.append(1))
    assert CountingSpeed.calls == len(log_tokens) == len(calls)
    report = cache.build([counting], source, log_tokens)
    assert CountingSpeed.calls == len(log_tokens)
    assert (report.tokens, report.built, report.kept) == (len(log_tokens), 0, len(log_tokens))
    (shard,) = (tmp_path / "counting_speed-v1").glob("road-a-*.npz")
    with np.load(shard, allow_pickle=False) as data:
        assert data["tokens"].tolist() == sorted(log_tokens)
        assert np.array_equal(
            data["speed"], np.stack([expected_speed(source, t) for t in sorted(log_tokens)])
        )


def test_layout_and_manifest(tmp_path, source, counting):
    from navsim_lite.training.feature_cache import log_digest

    FeatureCache(tmp_path).build([counting], source, source.tokens())
    folder = tmp_path / "counting_speed-v1"
    manifest = json.loads((folder / MANIFEST_FILE).read_text())
    assert manifest["name"] == "counting_speed" and manifest["version"] == 1
    assert manifest["keys"] == {"speed": {"shape": [3], "dtype": "float32"}}
    digest = log_digest(source.log_path("road-b"))
    assert len(digest) == 16 and (folder / f"road-b-{digest}.npz").is_file()


def test_version_bump_uses_a_new_folder(tmp_path, source, counting):
    tokens = source.tokens()
    cache = FeatureCache(tmp_path)
    cache.build([counting], source, tokens)
    cache.build([CountingSpeedV2()], source, tokens)
    assert CountingSpeed.calls == 2 * len(tokens)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["counting_speed-v1", "counting_speed-v2"]


@pytest.mark.parametrize(
    "changed, field", [(WiderSpeed, "'speed' with shape [4]"), (RenamedKeySpeed, "keys")]
)
def test_schema_change_under_the_same_version_is_refused(tmp_path, source, counting, changed, field):
    tokens = source.tokens()
    cache = FeatureCache(tmp_path)
    cache.build([counting], source, tokens[:1])
    with pytest.raises(InputError) as error:
        cache.build([changed()], source, tokens)
    message = str(error.value)
    assert (
        str(tmp_path / "counting_speed-v1") in message and field in message and "bump its version" in message
    )


def test_float16_only_where_no_value_changes(tmp_path, source, counting):
    FeatureCache(tmp_path).build([counting, HalvesTarget()], source, source.tokens())
    (halves,) = (tmp_path / "halves-v1").glob("road-a-*.npz")
    (speed,) = (tmp_path / "counting_speed-v1").glob("road-a-*.npz")
    with np.load(halves, allow_pickle=False) as data:
        assert data["halves"].dtype == np.float16 and data["flags"].dtype == np.uint8
    with np.load(speed, allow_pickle=False) as data:
        assert data["speed"].dtype == np.float32  # 0.1 has no exact float16
    arrays = FeatureCache(tmp_path).load([HalvesTarget()], source, source.tokens())
    assert arrays["halves"].dtype == np.float32 and arrays["flags"].dtype == np.uint8


def test_workers_give_the_same_arrays(tmp_path, source):
    tokens = source.tokens()
    one = FeatureCache(tmp_path / "one").load([CountingSpeed(), HalvesTarget()], source, tokens, workers=1)
    two = FeatureCache(tmp_path / "two").load([CountingSpeed(), HalvesTarget()], source, tokens, workers=2)
    assert all(np.array_equal(one[k], two[k]) and one[k].dtype == two[k].dtype for k in one)


def test_features_of_reads_the_shard_and_computes_what_it_lacks(tmp_path, source, counting):
    tokens = source.tokens()
    cache = FeatureCache(tmp_path)
    cache.build([counting], source, tokens[:-1])
    calls = CountingSpeed.calls
    for token in tokens[:-1]:
        sample = cache.features_of(counting, source.agent_input(token))
        assert np.array_equal(sample["speed"], expected_speed(source, token))
    assert CountingSpeed.calls == calls
    last = cache.features_of(counting, source.agent_input(tokens[-1]))
    assert CountingSpeed.calls == calls + 1 and np.array_equal(
        last["speed"], expected_speed(source, tokens[-1])
    )


def test_default_folder_follows_navsim_lite_cache(monkeypatch, tmp_path):
    monkeypatch.setenv("NAVSIM_LITE_CACHE", str(tmp_path))
    assert default_feature_cache_dir() == tmp_path / "features"
    assert FeatureCache().root == tmp_path / "features"


def test_in_memory_sources_are_refused(tmp_path):
    from navsim_lite.evaluation.sources import LogsSource
    from tests.fixtures.roads import log_on_map, walkway_road_map

    log = log_on_map(walkway_road_map(), (0.0, 0.0, 0.0), 1.0)
    with pytest.raises(InputError, match="keys shards by log file"):
        FeatureCache(tmp_path).load([CountingSpeed()], LogsSource([log]), log.tokens())
