"""A content-keyed cache of feature and target builder outputs, shared by every agent that uses a builder.

Layout::

    <root>/<builder name>-v<version>/builder.json            the keys, shapes and dtypes it emits
    <root>/<builder name>-v<version>/<log>-<digest>.npz      one shard per log: the tokens built so far

``digest`` is a BLAKE2b hash of the log file's bytes, so a regenerated log gets new shards whatever its
name, and two scene folders holding the same log share one. A shard holds ``tokens`` (sorted) and each
key's arrays stacked in that order; asking for more tokens of a log computes only the missing ones and
rewrites the shard atomically. A builder that changes its output bumps its ``version`` (a new folder);
one that emits other keys, shapes or dtypes under the same version is refused, naming what differs.

Storage is compact and lossless: integer arrays keep their dtype (the camera stays uint8), float arrays
are stored as float16 when every value of the shard survives the round trip exactly, else as they are.
Loads return the builder's own dtypes, so cached and freshly built arrays are the same numbers: an agent
scores the same with or without the cache. Shards are plain ``.npz`` read with ``allow_pickle=False``.
"""

from __future__ import annotations

import functools
import hashlib
import io
import json
import os
import time
from collections import OrderedDict
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from navsim_lite.agent import FeatureBuilder, TargetBuilder
from navsim_lite.errors import InputError
from navsim_lite.io.atomic import atomic_write
from navsim_lite.scene import AgentInput
from navsim_lite.scene.log import parse_token

CACHE_FOLDER = "features"
MANIFEST_FILE = "builder.json"
TOKENS_KEY = "tokens"  # the shard member listing its tokens; no builder may emit a key of that name
DIGEST_BYTES = 8  # 16 hex digits
_OPEN_SHARDS = 16  # shards kept decoded for per-token reads (evaluation): a chunk's tokens share a log

Builder = FeatureBuilder | TargetBuilder
OnToken = Callable[[], None]


def default_feature_cache_dir() -> Path:
    """``$NAVSIM_LITE_CACHE/features``, else ``~/.cache/navsim-lite/features``."""
    from navsim_lite.scenes.default import cache_dir

    return cache_dir() / CACHE_FOLDER


@dataclass(frozen=True)
class BuildReport:
    tokens: int  # distinct tokens asked for
    built: int  # tokens that some builder computed
    kept: int  # tokens every builder already had
    bytes: int  # size of the shards that hold them
    seconds: float


class FeatureCache:
    """The cache under ``root`` (default `default_feature_cache_dir`).

    ``source`` is a scene source whose logs are files (``source.log_path(log_name)``, as
    `navsim_lite.evaluation.sources.SceneDirSource` has); builders are `FeatureBuilder`s (given the
    token's `AgentInput`) and `TargetBuilder`s (given its `Scene`), in any mix.
    """

    def __init__(self, root: str | os.PathLike | None = None):
        self.root = Path(root) if root is not None else default_feature_cache_dir()
        self._shards: OrderedDict[Path, _Shard] = OrderedDict()
        self._schemas: dict[Path, dict[str, dict]] = {}  # fixed for a folder once its first shard exists

    def folder(self, builder: Builder) -> Path:
        return self.root / f"{builder.name}-v{builder.version}"

    # --- building and loading whole splits --------------------------------------------------------------
    def build(
        self,
        builders: Sequence[Builder],
        source: Any,
        tokens: Iterable[str],
        workers: int = 1,
        on_token: OnToken | None = None,
    ) -> BuildReport:
        """Compute and store what the shards of ``tokens`` lack; ``workers`` processes share the logs
        (the shards are the same for any number). ``on_token()`` is called once per token when all its
        arrays are on disk."""
        started = time.perf_counter()
        builders = [_checked_builder(b) for b in builders]
        manifests = [self._manifest(b) for b in builders]
        jobs: list[_LogJob] = []
        destinations: list[list[tuple[int, Path]]] = []  # per job: (builder index, shard) of each builder
        shard_paths: list[Path] = []
        kept = 0
        for log_name, log_tokens in _by_log(tokens).items():
            digest = log_digest(_log_file(source, log_name))
            missing: dict[int, tuple[Path, list[str]]] = {}
            for index, builder in enumerate(builders):
                path = self._shard_path(builder, log_name, digest)
                shard_paths.append(path)
                present = _shard_tokens(path)
                lacking = [t for t in log_tokens if t not in present]
                if lacking:
                    missing[index] = (path, lacking)
            to_build = len(set().union(*(set(lacking) for _, lacking in missing.values())))
            kept += len(log_tokens) - to_build
            _advance(on_token, len(log_tokens) - to_build)
            if missing:
                jobs.append(
                    _LogJob(
                        source, tuple(builders[i] for i in missing), tuple(t for _, t in missing.values())
                    )
                )
                destinations.append([(i, path) for i, (path, _) in missing.items()])
        built = 0
        for job_index, arrays in _run(jobs, workers):
            job = jobs[job_index]
            for (index, path), new_tokens, new_arrays in zip(
                destinations[job_index], job.tokens, arrays, strict=True
            ):
                manifests[index] = self._checked_schema(builders[index], manifests[index], new_arrays)
                self._extend_shard(path, new_tokens, new_arrays, manifests[index])
            done = len(set().union(*map(set, job.tokens)))
            built += done
            _advance(on_token, done)
        size = sum(p.stat().st_size for p in set(shard_paths) if p.is_file())
        return BuildReport(kept + built, built, kept, size, time.perf_counter() - started)

    def load(
        self,
        builders: Sequence[Builder],
        source: Any,
        tokens: Sequence[str],
        workers: int = 1,
        on_token: OnToken | None = None,
    ) -> dict[str, np.ndarray]:
        """Every key of every builder, stacked in the order of ``tokens`` (first axis), in the builders'
        dtypes; the logs whose shards lack some of them are built first (`build`)."""
        tokens = list(tokens)
        builders = [_checked_builder(b) for b in builders]
        if not tokens:
            return {}
        on_read = on_token
        if any(self._manifest(b) is None for b in builders):  # a builder's first run: build everything
            self.build(builders, source, tokens, workers, on_token)
            on_read = None  # every token is reported already
        schemas = [self._schema(b) for b in builders]
        out: dict[str, np.ndarray] = {}
        for schema in schemas:
            clash = set(schema) & set(out)
            if clash:
                raise InputError(f"two builders emit the same key {sorted(clash)[0]!r}")
            out.update({k: np.empty((len(tokens), *s["shape"]), dtype=s["dtype"]) for k, s in schema.items()})
        by_log: dict[str, list[int]] = {}
        for position, token in enumerate(tokens):
            by_log.setdefault(_log_of(token), []).append(position)
        incomplete: dict[str, list[int]] = {}
        for log_name, positions in by_log.items():  # one read per shard when the cache is warm
            paths = [self._shard_path(b, log_name, log_digest(_log_file(source, log_name))) for b in builders]
            shards = [_Shard.read(path) if path.is_file() else None for path in paths]
            if all(shard is not None and all(tokens[p] in shard.row for p in positions) for shard in shards):
                _fill(out, tokens, positions, shards)
                _advance(on_read, len({tokens[p] for p in positions}))
            else:
                incomplete[log_name] = positions
        if incomplete:
            wanted = [tokens[p] for positions in incomplete.values() for p in positions]
            self.build(builders, source, wanted, workers, on_token)
            for log_name, positions in incomplete.items():
                digest = log_digest(_log_file(source, log_name))
                _fill(
                    out,
                    tokens,
                    positions,
                    [_Shard.read(self._shard_path(b, log_name, digest)) for b in builders],
                )
        return out

    # --- one token at a time (evaluation) ---------------------------------------------------------------
    def features_of(self, builder: FeatureBuilder, agent_input: AgentInput) -> dict[str, np.ndarray]:
        """``builder``'s arrays for ``agent_input``: read from its shard where the token was built,
        else computed (and not stored: evaluation workers would race on the shards)."""
        refs = agent_input.sensors
        if refs is None or refs.log_path is None or not Path(refs.log_path).is_file():
            return builder.compute_features(agent_input)
        path = self._shard_path(builder, refs.log_name, log_digest(refs.log_path))
        shard = self._shards.get(path)
        if shard is None:
            if not path.is_file():
                return builder.compute_features(agent_input)
            shard = self._shards[path] = _Shard.read(path)
            while len(self._shards) > _OPEN_SHARDS:
                self._shards.popitem(last=False)
        self._shards.move_to_end(path)
        row = shard.row.get(agent_input.token)
        if row is None:
            return builder.compute_features(agent_input)
        schema = self._schema(builder)
        return {key: shard.arrays[key][row].astype(spec["dtype"]) for key, spec in schema.items()}

    # --- internals ------------------------------------------------------------------------------------
    def _shard_path(self, builder: Builder, log_name: str, digest: str) -> Path:
        safe = "".join(c if c.isalnum() or c in "-_." else "_" for c in log_name)
        return self.folder(builder) / f"{safe}-{digest}.npz"

    def _manifest(self, builder: Builder) -> dict[str, Any] | None:
        path = self.folder(builder) / MANIFEST_FILE
        if not path.is_file():
            return None
        try:
            return json.loads(path.read_text(encoding="utf-8"))
        except (OSError, ValueError) as error:
            raise InputError(f"{path}: cannot be read ({error}); delete the folder to rebuild it") from None

    def _schema(self, builder: Builder) -> dict[str, dict]:
        """``{key: {"shape", "dtype"}}`` of a builder that has shards."""
        folder = self.folder(builder)
        if folder not in self._schemas:
            manifest = self._manifest(builder)
            if manifest is None:
                raise InputError(
                    f"{folder}: holds shards but no {MANIFEST_FILE}; delete the folder to rebuild it"
                )
            self._schemas[folder] = manifest["keys"]
        return self._schemas[folder]

    def _checked_schema(self, builder: Builder, manifest: dict | None, arrays: dict[str, np.ndarray]) -> dict:
        """The builder's manifest: written on its first shard, compared with every later one."""
        keys = {k: {"shape": list(a.shape[1:]), "dtype": a.dtype.name} for k, a in sorted(arrays.items())}
        if manifest is None:
            manifest = {
                "name": builder.name,
                "version": builder.version,
                "builder": f"{type(builder).__module__}.{type(builder).__qualname__}",
                "keys": keys,
            }
            with atomic_write(self.folder(builder) / MANIFEST_FILE) as stream:
                stream.write((json.dumps(manifest, indent=1) + "\n").encode("utf-8"))
            return manifest
        difference = _schema_difference(manifest["keys"], keys)
        if difference:
            raise InputError(
                f"{self.folder(builder)}: builder {builder.name!r} version {builder.version} now emits "
                f"{difference}; bump its version"
            )
        return manifest

    def _extend_shard(self, path: Path, tokens: Sequence[str], arrays: dict, manifest: dict) -> None:
        """Add ``tokens`` (absent from the shard) and their arrays; rewrite the shard atomically."""
        old = _Shard.read(path) if path.is_file() else None
        all_tokens = np.array([*(old.tokens if old else ()), *tokens])
        order = np.argsort(all_tokens, kind="stable")
        stored = {TOKENS_KEY: all_tokens[order]}
        for key, spec in manifest["keys"].items():
            values = (
                arrays[key]
                if old is None
                else np.concatenate([old.arrays[key].astype(spec["dtype"]), arrays[key]])
            )
            stored[key] = _compact(values[order])
        buffer = io.BytesIO()
        np.savez(buffer, **stored)
        with atomic_write(path) as stream:
            stream.write(buffer.getbuffer())
        self._shards.pop(path, None)


def load(
    builders: Sequence[Builder],
    source: Any,
    tokens: Sequence[str],
    cache_dir: str | os.PathLike | None = None,
    on_token: OnToken | None = None,
    workers: int = 1,
) -> dict[str, np.ndarray]:
    """`FeatureCache.load` on the cache at ``cache_dir`` (default `default_feature_cache_dir`)."""
    return FeatureCache(cache_dir).load(builders, source, tokens, workers, on_token)


def shared_builders() -> list[Builder]:
    """The perception builders every learned agent shares (features, then targets)."""
    from navsim_lite.agents.perception.features import shared_feature_builders
    from navsim_lite.agents.perception.targets import shared_target_builders

    return [*shared_feature_builders(), *shared_target_builders()]


# --- shards -----------------------------------------------------------------------------------------------
@dataclass(frozen=True, eq=False)
class _Shard:
    tokens: tuple[str, ...]
    row: dict[str, int]
    arrays: dict[str, np.ndarray]

    @classmethod
    def read(cls, path: Path) -> _Shard:
        with np.load(path, allow_pickle=False) as data:
            arrays = {key: data[key] for key in data.files}
        tokens = tuple(arrays.pop(TOKENS_KEY).tolist())
        return cls(tokens, {t: i for i, t in enumerate(tokens)}, arrays)


def _fill(out: dict[str, np.ndarray], tokens: list[str], positions: list[int], shards: list[_Shard]) -> None:
    """Copy the rows of ``tokens[positions]`` from a log's shards into the output arrays."""
    for shard in shards:
        rows = [shard.row[tokens[p]] for p in positions]
        for key, values in shard.arrays.items():
            out[key][positions] = values[rows]


def _shard_tokens(path: Path) -> set[str]:
    if not path.is_file():
        return set()
    with np.load(path, allow_pickle=False) as data:
        return set(data[TOKENS_KEY].tolist())


def _compact(values: np.ndarray) -> np.ndarray:
    """float16 when that changes no value, else the array as it is."""
    if values.dtype.kind == "f" and values.dtype.itemsize > 2:
        half = values.astype(np.float16)
        if np.array_equal(half.astype(values.dtype), values):
            return half
    return values


def _schema_difference(cached: dict, now: dict) -> str | None:
    """What differs between two ``{key: {"shape", "dtype"}}`` schemas, in words, or None."""
    if set(cached) != set(now):
        return f"keys {sorted(now)} (the cache holds {sorted(cached)})"
    for key in sorted(now):
        for field in ("shape", "dtype"):
            if cached[key][field] != now[key][field]:
                return f"{key!r} with {field} {now[key][field]} (the cache holds {cached[key][field]})"
    return None


def log_digest(path: str | os.PathLike) -> str:
    """BLAKE2b of the file's bytes (16 hex digits); remembered per (path, size, mtime) in this process."""
    stat = os.stat(path)
    key = (os.path.abspath(path), stat.st_size, stat.st_mtime_ns)
    digest = _digests.get(key)
    if digest is None:
        hasher = hashlib.blake2b(digest_size=DIGEST_BYTES)
        with open(path, "rb") as stream:
            for block in iter(lambda: stream.read(1 << 20), b""):
                hasher.update(block)
        digest = _digests[key] = hasher.hexdigest()
    return digest


_digests: dict[tuple, str] = {}


# --- computing one log's missing arrays (in a worker process when workers > 1) ------------------------
@dataclass(frozen=True, eq=False)
class _LogJob:
    source: Any
    builders: tuple[Builder, ...]
    tokens: tuple[list[str], ...]  # per builder, the (sorted) tokens of the log it lacks


def _compute_log(job: _LogJob) -> list[dict[str, np.ndarray]]:
    """Per builder, the arrays of the tokens it lacks, stacked in the order of its ``job.tokens``."""
    samples: list[list[dict[str, np.ndarray]]] = [[] for _ in job.builders]
    for token in sorted(set().union(*map(set, job.tokens))):  # each builder's tokens are in this order too
        data = _TokenData(job.source, token)
        for built, builder, wanted in zip(samples, job.builders, job.tokens, strict=True):
            if token in wanted:
                built.append(_sample(builder, data))
    return [_stack(b, t, s) for b, t, s in zip(job.builders, job.tokens, samples, strict=True)]


class _TokenData:
    """A token's agent input and scene, each read once and only if a builder needs it."""

    def __init__(self, source, token: str):
        self.source, self.token = source, token

    @functools.cached_property
    def agent_input(self) -> AgentInput:
        return self.source.agent_input(self.token)

    @functools.cached_property
    def scene(self):
        return self.source.scene(self.token)


def _sample(builder: Builder, data: _TokenData) -> dict[str, np.ndarray]:
    try:
        if isinstance(builder, FeatureBuilder):
            arrays = builder.compute_features(data.agent_input)
        else:
            arrays = builder.compute_targets(data.scene)
    except InputError as error:
        raise InputError(f"builder {builder.name!r}, token {data.token}: {error}") from None
    if TOKENS_KEY in arrays:
        raise InputError(f"builder {builder.name!r} emits a key {TOKENS_KEY!r}, which the cache reserves")
    return {key: np.asarray(value) for key, value in arrays.items()}


def _stack(
    builder: Builder, tokens: Sequence[str], samples: list[dict[str, np.ndarray]]
) -> dict[str, np.ndarray]:
    first = samples[0]
    for token, sample in zip(tokens, samples, strict=True):
        difference = _schema_difference(_sample_schema(first), _sample_schema(sample))
        if difference:
            raise InputError(
                f"builder {builder.name!r}: token {token} gives {difference} (token {tokens[0]} gave the other)"
            )
    return {key: np.stack([s[key] for s in samples]) for key in first}


def _sample_schema(sample: dict[str, np.ndarray]) -> dict:
    return {k: {"shape": list(a.shape), "dtype": a.dtype.name} for k, a in sample.items()}


def _run(jobs: list[_LogJob], workers: int):
    """``(index, arrays)`` per job, in worker processes when ``workers`` > 1 (in the order they finish)."""
    if workers <= 1 or len(jobs) <= 1:
        for index, job in enumerate(jobs):
            yield index, _compute_log(job)
        return
    import multiprocessing
    from concurrent.futures import ProcessPoolExecutor, as_completed

    # spawn, not fork: the parent may hold torch or BLAS thread pools, which do not survive a fork
    pool = ProcessPoolExecutor(min(workers, len(jobs)), mp_context=multiprocessing.get_context("spawn"))
    try:
        futures = {pool.submit(_compute_log, job): index for index, job in enumerate(jobs)}
        for future in as_completed(futures):
            yield futures[future], future.result()
    finally:  # interrupted or failed: drop the queued logs instead of finishing them
        pool.shutdown(wait=True, cancel_futures=True)


# --- helpers ----------------------------------------------------------------------------------------------
def _checked_builder(builder: Builder) -> Builder:
    if not isinstance(builder, (FeatureBuilder, TargetBuilder)):
        raise InputError(f"{type(builder).__name__} is neither a FeatureBuilder nor a TargetBuilder")
    name = builder.name
    if not isinstance(name, str) or not name or not all(c.isalnum() or c in "-_." for c in name):
        raise InputError(
            f"{type(builder).__name__}: name {name!r} cannot key the cache (letters, digits, -_.)"
        )
    if not isinstance(builder.version, int) or builder.version < 0:
        raise InputError(f"builder {name!r}: version {builder.version!r} is not a non-negative integer")
    return builder


def _log_of(token: str) -> str:
    try:
        return parse_token(token)[0]
    except ValueError as error:
        raise InputError(f"token {token!r}: {error}") from None


def _by_log(tokens: Iterable[str]) -> dict[str, list[str]]:
    """Distinct tokens grouped by log (logs in order of first appearance, tokens sorted)."""
    groups: dict[str, set[str]] = {}
    for token in tokens:
        groups.setdefault(_log_of(token), set()).add(token)
    return {log_name: sorted(group) for log_name, group in groups.items()}


def _log_file(source: Any, log_name: str) -> Path:
    log_path = getattr(source, "log_path", None)
    if log_path is None:
        raise InputError(
            f"the feature cache keys shards by log file, and {type(source).__name__} has none; "
            "use a scene folder (SceneDirSource)"
        )
    return Path(log_path(log_name))


def _advance(on_token: OnToken | None, count: int) -> None:
    if on_token is not None:
        for _ in range(count):
            on_token()


__all__ = [
    "BuildReport",
    "FeatureCache",
    "default_feature_cache_dir",
    "load",
    "log_digest",
    "shared_builders",
]
