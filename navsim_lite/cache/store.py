"""Dataclasses of arrays to and from a flat ``.npz`` (``allow_pickle=False``), written atomically.

Arrays are stored as they are; scalars, strings and tuples of strings go into one JSON record;
nested dataclasses recurse (fields starting with ``_`` are derived caches and are skipped); lists of
`Polygon` are flattened to vertex and ring-offset arrays (and load as `FlatPolygons`); lists of frozensets
of strings (per-step red lanes) go into the JSON record as sorted lists; an `ArrayBundle` (many named
arrays) is stored as one byte array. The classes to rebuild are recorded by name and must live in ``navsim_lite``: loading never runs
arbitrary code and never unpickles.
"""

from __future__ import annotations

import dataclasses
import importlib
import io
import json
import os
import tempfile
import zipfile
from pathlib import Path
from typing import Any

import numpy as np

from navsim_lite.errors import NavsimLiteError
from navsim_lite.scene.map import FlatPolygons, Polygon

_META_KEY = "__meta__"
# zlib's fastest level: half the time of the default (a metric-cache entry ~9 instead of ~17 ms on a real
# map) for files about 10 % larger.
COMPRESS_LEVEL = 1


class CacheFileError(NavsimLiteError):
    """A cache file is unreadable or was written by something else."""


def _class_name(obj) -> str:
    cls = type(obj)
    return f"{cls.__module__}:{cls.__qualname__}"


def _load_class(name: str, path: str):
    module, _, qualname = name.partition(":")
    if not module.startswith("navsim_lite."):
        raise CacheFileError(f"{path}: refuses to rebuild class {name!r} (not part of navsim_lite)")
    try:
        obj = importlib.import_module(module)
        for part in qualname.split("."):
            obj = getattr(obj, part)
    except (ImportError, AttributeError):
        # written by an older navsim-lite whose class has moved: the caller rebuilds the entry
        raise CacheFileError(f"{path}: class {name!r} no longer exists") from None
    return obj


@dataclasses.dataclass(frozen=True, eq=False)
class ArrayBundle:
    """Named arrays stored as one byte array and an index in the JSON record: every stored array costs a
    member lookup and a header parse when loaded (~50-200 us here), so the few dozen small arrays of a
    scene's scoring structures would cost more to load one by one than they save. Integer arrays are
    stored in the narrowest integer type that holds their values (a third of the bytes to inflate) and
    widened again on load, so loaded arrays equal the saved ones, dtype included (floats are views of the
    byte array)."""

    arrays: dict[str, np.ndarray]


_NARROW = (np.int8, np.int16, np.int32)


def _narrowest(value: np.ndarray) -> np.dtype:
    if value.dtype.kind not in "iu" or value.size == 0:
        return value.dtype
    low, high = value.min(), value.max()
    for dtype in _NARROW:
        info = np.iinfo(dtype)
        if info.min <= low and high <= info.max:
            return np.dtype(dtype)
    return value.dtype


def _encode_bundle(bundle: ArrayBundle, key: str, arrays: dict) -> dict:
    """One byte array holding every array (narrowed), each at an offset aligned to 8 bytes."""
    chunks: list[bytes] = []
    index = []
    offset = 0
    for name, value in bundle.arrays.items():
        value = np.asarray(value)
        if value.dtype == object:
            raise TypeError(f"{key}.{name}: object arrays cannot be stored without pickle")
        stored = _narrowest(value)
        data = np.ascontiguousarray(value, dtype=stored).tobytes()
        index.append([name, value.dtype.name, stored.name, list(value.shape), offset])
        chunks.append(data + bytes(-len(data) % 8))
        offset += len(chunks[-1])
    arrays[f"{key}.bytes"] = np.frombuffer(b"".join(chunks), dtype=np.uint8)
    return {"kind": "bundle", "index": index}


def _decode_bundle(spec: dict, key: str, arrays, path: str) -> ArrayBundle:
    blob = arrays[f"{key}.bytes"]
    out = {}
    for name, dtype, stored, shape, offset in spec["index"]:
        try:
            stored = np.dtype(stored)
            size = int(np.prod(shape, dtype=np.int64)) * stored.itemsize
            if stored.kind not in "biuf" or offset < 0 or offset + size > len(blob):
                raise ValueError(f"{size} bytes of {stored} at offset {offset} in {len(blob)}")
            out[name] = blob[offset : offset + size].view(stored).astype(dtype, copy=False).reshape(shape)
        except (TypeError, ValueError) as error:  # a damaged index: say where, as for any unreadable file
            raise CacheFileError(f"{path}: array {key}.{name} cannot be read ({error})") from None
    return ArrayBundle(out)


def _flatten_polygons(polygons: list[Polygon], key: str, arrays: dict) -> dict:
    flat = FlatPolygons.of(polygons)
    arrays[f"{key}.vertices"] = flat.vertices
    arrays[f"{key}.ring_sizes"] = flat.ring_sizes
    arrays[f"{key}.ring_counts"] = flat.ring_counts
    return {"kind": "polygons"}


def _unflatten_polygons(key: str, arrays) -> FlatPolygons:
    return FlatPolygons(arrays[f"{key}.vertices"], arrays[f"{key}.ring_sizes"], arrays[f"{key}.ring_counts"])


def _encode(value: Any, key: str, arrays: dict) -> Any:
    if isinstance(value, np.ndarray):
        if value.dtype == object:
            raise TypeError(f"{key}: object arrays cannot be stored without pickle")
        arrays[key] = value
        return {"kind": "array"}
    if isinstance(value, ArrayBundle):
        return _encode_bundle(value, key, arrays)
    if dataclasses.is_dataclass(value) and not isinstance(value, type):
        fields = {
            f.name: _encode(getattr(value, f.name), f"{key}.{f.name}", arrays)
            for f in dataclasses.fields(value)
        }
        return {"kind": "dataclass", "class": _class_name(value), "fields": fields}
    if isinstance(value, FlatPolygons):
        return _flatten_polygons(value, key, arrays)
    if isinstance(value, (list, tuple)) and value and all(isinstance(v, Polygon) for v in value):
        return _flatten_polygons(list(value), key, arrays)
    if isinstance(value, list) and value and all(isinstance(v, frozenset) for v in value):
        return {"kind": "sets", "value": [sorted(_plain(item, key) for item in v) for v in value]}
    if isinstance(value, (list, tuple)):
        return {
            "kind": "tuple" if isinstance(value, tuple) else "list",
            "value": [_plain(v, key) for v in value],
        }
    return {"kind": "value", "value": _plain(value, key)}


def _plain(value: Any, key: str) -> Any:
    if isinstance(value, (np.integer, np.floating, np.bool_)):
        return value.item()
    if value is None or isinstance(value, (bool, int, float, str)):
        return value
    raise TypeError(f"{key}: cannot store {type(value).__name__} in the cache")


def _decode(spec: dict, key: str, arrays, path: str) -> Any:
    kind = spec["kind"]
    if kind == "array":
        return arrays[key]
    if kind == "dataclass":
        cls = _load_class(spec["class"], path)
        return cls(**{name: _decode(s, f"{key}.{name}", arrays, path) for name, s in spec["fields"].items()})
    if kind == "polygons":
        return _unflatten_polygons(key, arrays)
    if kind == "bundle":
        return _decode_bundle(spec, key, arrays, path)
    if kind == "tuple":
        return tuple(spec["value"])
    if kind == "list":
        return list(spec["value"])
    if kind == "sets":
        return [frozenset(items) for items in spec["value"]]
    return spec["value"]


def save_record(path: Path, record: dict[str, Any], meta: dict[str, Any]) -> None:
    """Write ``record`` (name -> array, dataclass or plain value) and JSON ``meta`` atomically."""
    arrays: dict[str, np.ndarray] = {}
    layout = {name: _encode(value, name, arrays) for name, value in record.items()}
    arrays[_META_KEY] = np.array(json.dumps({"meta": meta, "layout": layout}, sort_keys=True))
    buffer = io.BytesIO()
    # Written entry by entry with a fixed timestamp (np.savez stamps the current time), so that the same
    # record gives the same bytes.
    with zipfile.ZipFile(buffer, "w", compression=zipfile.ZIP_DEFLATED) as archive:
        for name, array in arrays.items():
            info = zipfile.ZipInfo(f"{name}.npy", date_time=(1980, 1, 1, 0, 0, 0))
            info.compress_type = zipfile.ZIP_DEFLATED
            info._compresslevel = COMPRESS_LEVEL  # public as compress_level from Python 3.13 only
            with archive.open(info, "w", force_zip64=True) as handle:
                np.lib.format.write_array(handle, np.asanyarray(array), allow_pickle=False)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "wb") as handle:
            handle.write(buffer.getvalue())
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def read_meta(path: Path) -> dict[str, Any]:
    """Only the JSON ``meta`` of a record (cheap: the arrays are not decompressed)."""
    try:
        with np.load(path, allow_pickle=False) as data:
            return json.loads(str(data[_META_KEY]))["meta"]
    except (OSError, ValueError, KeyError) as error:
        raise CacheFileError(f"{path}: not a navsim-lite cache file ({error})") from None


def load_record(path: Path) -> tuple[dict[str, Any], dict[str, Any]]:
    """(record, meta) as written by `save_record`."""
    try:
        with np.load(path, allow_pickle=False) as data:
            arrays = {name: data[name] for name in data.files}
        header = json.loads(str(arrays.pop(_META_KEY)))
    except (OSError, ValueError, KeyError) as error:
        raise CacheFileError(f"{path}: not a navsim-lite cache file ({error})") from None
    record = {name: _decode(spec, name, arrays, str(path)) for name, spec in header["layout"].items()}
    return record, header["meta"]
