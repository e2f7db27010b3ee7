import json
from dataclasses import dataclass

import numpy as np
import pytest

from navsim_lite.cache.store import ArrayBundle, CacheFileError, load_record, read_meta, save_record
from navsim_lite.planning.forecasts import ObjectFrames
from navsim_lite.scene import Polygon
from navsim_lite.scene.map import FlatPolygons


@dataclass
class Outsider:
    value: np.ndarray


def test_round_trip_keeps_arrays_nested_dataclasses_and_polygons(tmp_path):
    frames = ObjectFrames(
        tokens=np.array(["a", "b"]),
        types=np.array([0, 3], np.int8),
        boxes=np.arange(24.0).reshape(2, 2, 6),
        velocities=np.zeros((2, 2, 2)),
        present=np.array([[True, False], [True, True]]),
    )
    polygons = [
        Polygon(np.array([[0, 0], [1, 0], [1, 1]])),
        Polygon(np.array([[0, 0], [9, 0], [9, 9], [0, 9]]), (np.array([[1, 1], [2, 1], [2, 2]]),)),
    ]
    path = tmp_path / "x" / "entry.npz"
    save_record(path, {"frames": frames, "polygons": polygons, "ids": ("r1", "r2"), "n": 3}, {"key": "abc"})
    record, meta = load_record(path)
    assert meta == {"key": "abc"} and read_meta(path) == meta
    assert isinstance(record["frames"], ObjectFrames)
    np.testing.assert_array_equal(record["frames"].boxes, frames.boxes)
    np.testing.assert_array_equal(record["frames"].tokens, ["a", "b"])
    assert record["ids"] == ("r1", "r2") and record["n"] == 3
    assert len(record["polygons"][1].interiors) == 1
    np.testing.assert_array_equal(record["polygons"][1].interiors[0], polygons[1].interiors[0])
    assert list(path.parent.iterdir()) == [path]  # no temporary file left behind


def test_refuses_foreign_classes_and_garbage(tmp_path):
    path = tmp_path / "entry.npz"
    save_record(path, {"thing": Outsider(np.zeros(2))}, {})
    with pytest.raises(CacheFileError, match="not part of navsim_lite"):
        load_record(path)
    path.write_bytes(b"not a zip")
    with pytest.raises(CacheFileError, match="not a navsim-lite cache file"):
        read_meta(path)


def test_same_record_same_bytes(tmp_path):
    record = {"a": np.arange(5.0), "b": ("x",)}
    save_record(tmp_path / "one.npz", record, {"key": "k"})
    save_record(tmp_path / "two.npz", record, {"key": "k"})
    assert (tmp_path / "one.npz").read_bytes() == (tmp_path / "two.npz").read_bytes()


def test_a_class_that_has_moved_since_the_entry_was_written_is_a_cache_file_error(tmp_path):
    path = tmp_path / "entry.npz"
    frames = ObjectFrames(
        ["a"], np.array([1]), np.zeros((1, 1, 6)), np.zeros((1, 1, 2)), np.ones((1, 1), bool)
    )
    save_record(path, {"frames": frames}, {})
    # rewrite the layout as an older version wrote it, before ScoringScene left navsim_lite.metrics.scene
    with np.load(path) as archive:
        arrays = dict(archive)
    arrays["__meta__"] = np.array(
        str(arrays["__meta__"]).replace(
            "navsim_lite.planning.forecasts:ObjectFrames", "navsim_lite.metrics.scene:ScoringScene"
        )
    )
    np.savez(path, **arrays)
    with pytest.raises(CacheFileError, match="no longer exists"):
        load_record(path)


def test_an_array_bundle_round_trips_bit_for_bit_with_its_dtypes(tmp_path):
    arrays = {
        "floats": np.array([[np.pi, -0.0], [np.inf, np.nan]]),
        "small": np.array([0, 5, -3], dtype=np.int64),  # stored narrowed, loaded as int64
        "large": np.array([2**40, -1], dtype=np.int64),
        "members": np.arange(70000, dtype=np.int32),
        "flags": np.array([True, False]),
        "empty": np.zeros((0, 2, 2)),
        "scalar": np.array(2.5),
    }
    save_record(tmp_path / "b.npz", {"bundle": ArrayBundle(arrays)}, {})
    loaded = load_record(tmp_path / "b.npz")[0]["bundle"].arrays
    assert list(loaded) == list(arrays)
    for name, value in arrays.items():
        assert loaded[name].dtype == value.dtype and loaded[name].shape == value.shape, name
        assert loaded[name].tobytes() == value.tobytes(), name


@pytest.mark.parametrize(
    "damage",
    [("offset", 10**6), ("shape", [10**6]), ("stored", "object"), ("stored", "no-such-type")],
    ids=lambda damage: damage[0] if isinstance(damage, tuple) else str(damage),
)
def test_a_damaged_bundle_index_is_a_cache_file_error_naming_the_array(tmp_path, damage):
    path = tmp_path / "b.npz"
    save_record(path, {"bundle": ArrayBundle({"values": np.arange(4.0)})}, {})
    with np.load(path) as archive:
        arrays = dict(archive)
    header = json.loads(str(arrays["__meta__"]))
    field = {"stored": 2, "shape": 3, "offset": 4}[damage[0]]
    header["layout"]["bundle"]["index"][0][field] = damage[1]
    arrays["__meta__"] = np.array(json.dumps(header))
    np.savez(path, **arrays)
    with pytest.raises(CacheFileError, match=r"b\.npz: array bundle\.values cannot be read"):
        load_record(path)


def test_loaded_polygons_are_flat_until_asked_for_and_store_again_unchanged(tmp_path):
    polygons = [
        Polygon(np.array([[0, 0], [1, 0], [1, 1]])),
        Polygon(np.array([[0, 0], [9, 0], [9, 9], [0, 9]]), (np.array([[1, 1], [2, 1], [2, 2]]),)),
    ]
    save_record(tmp_path / "a.npz", {"polygons": polygons}, {})
    loaded = load_record(tmp_path / "a.npz")[0]["polygons"]
    assert isinstance(loaded, FlatPolygons) and len(loaded) == 2 and loaded._polygons is None
    np.testing.assert_array_equal(loaded.ring_counts, [1, 2])
    assert [len(p.interiors) for p in loaded] == [0, 1]
    np.testing.assert_array_equal(loaded[1].exterior, polygons[1].exterior)
    save_record(tmp_path / "b.npz", {"polygons": loaded}, {})
    assert (tmp_path / "a.npz").read_bytes() == (tmp_path / "b.npz").read_bytes()
