"""The metric cache: per token the PDM-Closed reference, the scorer's `ScoringScene` and the scorer's map
structures of that scene (the polygons' bands, bounds and candidate grid, the layer masks, the centreline
chunks: `navsim_lite.scoring.pack.pack_structures`), on disk, so that scoring a token never rebuilds them.

Layout: ``ROOT/PROFILE/LOG/TOKEN.npz``. Each file records the key it was built for: a digest of the
scene's content, of the scorer, simulator and planner code, and of the profile. `MetricCache.get`
rebuilds an entry whose key no longer matches, so editing a log or the scorer invalidates exactly
what it must; scoring a plan against a valid entry never re-runs PDM-Closed.
"""

from __future__ import annotations

import hashlib
import sys
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from navsim_lite.cache.scene import scene_digest
from navsim_lite.cache.store import ArrayBundle, CacheFileError, load_record, read_meta, save_record
from navsim_lite.scene.log import parse_token
from navsim_lite.scene.scene import Scene

REFERENCE_INTERVAL_S = 0.1
# 2: entries hold the scene's scoring structures. An entry of another format is rebuilt, saying so once.
FORMAT = "navsim-lite-metric-cache/2"
# Code the entries depend on (packages or modules): the scorer, the simulator, the geometry they use,
# the reference planner (not the MPC, which no entry uses) and the cache's own scene building.
_CODE = (
    "navsim_lite.metrics",
    "navsim_lite.simulation",
    "navsim_lite.scoring",
    "navsim_lite.geometry",
    "navsim_lite.planning.forecasts",
    "navsim_lite.planning.idm",
    "navsim_lite.planning.pdm_closed",
    "navsim_lite.planning.route",
    "navsim_lite.cache.scene",
)

_CODE_VERSION: str | None = None


def code_version() -> str:
    """Digest of the source of every package an entry depends on (memoised per process)."""
    global _CODE_VERSION
    if _CODE_VERSION is None:
        import importlib.util

        digest = hashlib.blake2b(digest_size=16)
        digest.update(FORMAT.encode())
        files: list[Path] = []
        for name in _CODE:
            spec = importlib.util.find_spec(name)
            if spec is None:
                continue
            if spec.submodule_search_locations:
                for location in spec.submodule_search_locations:
                    files.extend(sorted(Path(location).rglob("*.py")))
            elif spec.origin:
                files.append(Path(spec.origin))
        for path in files:
            digest.update(path.name.encode())
            digest.update(path.read_bytes())
        _CODE_VERSION = digest.hexdigest()
    return _CODE_VERSION


def entry_key(scene: Scene, profile: str) -> str:
    digest = hashlib.blake2b(digest_size=16)
    for part in (scene_digest(scene), code_version(), profile):
        digest.update(part.encode())
    return digest.hexdigest()


@dataclass(frozen=True, eq=False)
class CacheEntry:
    """One token's cached scoring context."""

    token: str
    key: str
    profile: str
    scoring_scene: object  # navsim_lite.scoring.scoring_scene.ScoringScene
    reference_poses: np.ndarray  # (51, 3) global PDM-Closed poses at 0, 0.1 .. 5.0 s

    def score(
        self,
        plan_local: np.ndarray,
        interval_s: float = 0.5,
        explain: bool = True,
        version: str = "v1",
        human: dict[str, float] | None = None,
        alone: bool = False,
    ):
        """Score plans ``(N, 3)`` or ``(P, N, 3)`` (rear axle, current ego frame, at ``interval_s``
        steps) against the cached reference; returns the scorer's `ScoreResult` (without explanations when
        ``explain`` is False). ``version`` "v2" scores EPDMS, with ``human`` the penalty filter's human
        sub-scores; ``alone`` scores the plans by themselves (EP normalised over them, no reference), as
        v2 scores the human."""
        from navsim_lite.scoring import score_plans

        return score_plans(
            self.scoring_scene,
            plan_local,
            interval_s,
            reference_poses_global=None if alone else self.reference_poses,
            profile=self.profile,
            version=version,
            semantics="batch" if alone else "candidate",
            human=human,
            explain=explain,
        )


def build_entry(scene: Scene, profile: str = "navsim-v1.1") -> CacheEntry:
    """Compute a token's entry: the ground-truth scoring scene and the PDM-Closed reference."""
    from navsim_lite.cache.scene import scoring_scene_from_scene
    from navsim_lite.planning.pdm_closed import plan_scene

    plan = plan_scene(scene, profile, recorded_stops=True)  # the reference knows where the human waits
    return CacheEntry(
        token=scene.token,
        key=entry_key(scene, profile),
        profile=profile,
        scoring_scene=scoring_scene_from_scene(scene, (plan.context.route, plan.context.centerline)),
        reference_poses=plan.trajectory,
    )


class MetricCache:
    """Cached entries under ``root``; ``scenes`` (a `SceneSet`, or anything with ``.scene(token)``)
    supplies the scenes that `get` needs to check and build entries."""

    def __init__(self, root: str | Path, scenes=None, profile: str = "navsim-v1.1"):
        from navsim_lite.simulation.profiles import check_profile

        check_profile(profile)
        self.root = Path(root)
        self.scenes = scenes
        self.profile = profile

    def path(self, token: str) -> Path:
        log_name, _ = parse_token(token)
        return self.root / self.profile / log_name / f"{token}.npz"

    def _scene(self, token: str) -> Scene:
        if self.scenes is None:
            from navsim_lite.errors import InputError

            raise InputError(f"metric cache {self.root}: no scene set given, cannot check or build {token!r}")
        return self.scenes.scene(token)

    def is_current(self, scene: Scene) -> bool:
        path = self.path(scene.token)
        if not path.is_file():
            return False
        try:
            return read_meta(path).get("key") == entry_key(scene, self.profile)
        except CacheFileError:
            return False

    def get(self, token: str) -> CacheEntry:
        """The entry of ``token``, built and stored first if missing or stale."""
        return self.get_scene(self._scene(token))

    def get_scene(self, scene: Scene) -> CacheEntry:
        path = self.path(scene.token)
        key = entry_key(scene, self.profile)
        if path.is_file():
            try:
                entry = load_entry(path)
                if entry.key == key:
                    return entry
            except OldFormatError as error:
                _note_old_format(self.root, error)
            except (CacheFileError, KeyError, TypeError):
                pass  # unreadable or from an older layout: rebuild below
        entry = build_entry(scene, self.profile)
        self.put(entry)
        return entry

    def put(self, entry: CacheEntry) -> None:
        save_entry(self.path(entry.token), entry)


class OldFormatError(CacheFileError):
    """An entry written in another `FORMAT`."""


def save_entry(path: Path, entry: CacheEntry) -> None:
    """Write ``entry`` with its scoring scene's structures (`pack_structures`)."""
    from navsim_lite.scoring.pack import pack_structures

    record = {
        "scoring_scene": entry.scoring_scene,
        "reference_poses": entry.reference_poses,
        "structures": ArrayBundle(pack_structures(entry.scoring_scene)),
    }
    meta = {"key": entry.key, "token": entry.token, "profile": entry.profile, "format": FORMAT}
    save_record(path, record, meta)


def load_entry(path: Path) -> CacheEntry:
    """The entry `save_entry` wrote, its scoring scene carrying the stored structures (so that scoring it
    rebuilds nothing); `OldFormatError` for an entry of another format."""
    from navsim_lite.scoring.pack import attach_structures

    record, meta = load_record(path)
    if meta.get("format") != FORMAT:
        raise OldFormatError(f"{path}: format {meta.get('format')!r}, this navsim-lite reads {FORMAT!r}")
    attach_structures(record["scoring_scene"], record["structures"].arrays)
    return CacheEntry(
        meta["token"], meta["key"], meta["profile"], record["scoring_scene"], record["reference_poses"]
    )


_NOTED_ROOTS: set[Path] = set()


def _note_old_format(root: Path, error: OldFormatError) -> None:
    """One line per cache folder and process when entries of another format are met (and rebuilt)."""
    if root not in _NOTED_ROOTS:
        _NOTED_ROOTS.add(root)
        print(
            f"metric cache {root}: {error} (entries now hold the scene's scoring structures); "
            "rebuilding such entries",
            file=sys.stderr,
        )


@dataclass
class BuildReport:
    built: int = 0
    reused: int = 0
    failed: dict[str, str] | None = None


def _build_log(args: tuple[str, str, str, Sequence[str]]) -> tuple[int, int, dict[str, str]]:
    """Worker: check and build the entries of one log's tokens (the log is read once)."""
    cache_root, scenes_root, profile, tokens = args
    from navsim_lite.io import SceneSet

    cache = MetricCache(cache_root, SceneSet(scenes_root), profile)
    built = reused = 0
    failed: dict[str, str] = {}
    for token in tokens:
        try:
            scene = cache.scenes.scene(token)
            if cache.is_current(scene):
                reused += 1
            else:
                cache.put(build_entry(scene, profile))
                built += 1
        except Exception as error:  # one bad token must not stop the build; it is reported
            failed[token] = f"{type(error).__name__}: {error}"
    return built, reused, failed


def group_by_log(tokens: Iterable[str]) -> dict[str, list[str]]:
    groups: dict[str, list[str]] = {}
    for token in tokens:
        groups.setdefault(parse_token(token)[0], []).append(token)
    return groups


def build_cache(
    cache_root: str | Path,
    scenes_root: str | Path,
    tokens: Sequence[str],
    profile: str = "navsim-v1.1",
    workers: int = 1,
    on_log_done: Callable[[int], None] | None = None,
) -> BuildReport:
    """Build (or check) the entries of ``tokens``, one log per task over ``workers`` processes.
    Already current entries are kept, so an interrupted build resumes where it stopped; results do
    not depend on ``workers`` (each entry depends on its own scene only)."""
    jobs = [(str(cache_root), str(scenes_root), profile, group) for group in group_by_log(tokens).values()]
    report = BuildReport(failed={})

    def collect(result, num_tokens):
        built, reused, failed = result
        report.built += built
        report.reused += reused
        report.failed.update(failed)
        if on_log_done:
            on_log_done(num_tokens)

    if workers <= 1:
        for job in jobs:
            collect(_build_log(job), len(job[3]))
        return report
    from concurrent.futures import ProcessPoolExecutor, as_completed

    with ProcessPoolExecutor(max_workers=workers) as pool:
        futures = {pool.submit(_build_log, job): len(job[3]) for job in jobs}
        for future in as_completed(futures):
            collect(future.result(), futures[future])
    return report
