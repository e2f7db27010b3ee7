"""The runner's scorer: the metric cache (PDM-Closed reference + scoring scene per token), built on
demand and shared between runs (entries are keyed by scene content and scorer code, so sharing is safe)."""

from __future__ import annotations

import math
import os
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from navsim_lite.agent import Trajectory
from navsim_lite.scene import Scene

DEFAULT_PROFILE = "navsim-v1.1"


def default_cache_dir() -> Path:
    """``$NAVSIM_LITE_CACHE/metric_cache``, else ``~/.cache/navsim-lite/metric_cache``."""
    root = os.environ.get("NAVSIM_LITE_CACHE")
    return (Path(root) if root else Path.home() / ".cache" / "navsim-lite") / "metric_cache"


class MetricCacheScorer:
    """Scores a plan against the token's cache entry; the row holds NAVSIM's columns and the scorer's
    explanation columns."""

    def __init__(self, source, cache_root: Path, profile: str = DEFAULT_PROFILE):
        from navsim_lite.cache.metric_cache import MetricCache, code_version

        self.cache = MetricCache(cache_root, source, profile)
        self.profile = profile
        self.version = code_version()
        self._last: tuple[Scene, Any] | None = None

    def score(self, scene: Scene, trajectory: Trajectory) -> dict[str, Any]:
        result = self._entry(scene).score(trajectory.poses, interval_s=trajectory.interval_s)
        row = result.rows()[0]
        reason = row.pop("reason", None)
        if reason:
            row["error"] = f"plan rejected by the scorer: {reason}"
        row["explanation"] = " | ".join(f"{e.metric}: {e.message}" for e in result.explanations[0])
        row["progress_m"] = float(result.progress_raw_m[0])
        if result.reference is not None:
            row["reference_progress_m"] = float(result.reference.progress_raw_m[0])
        row["time_to_at_fault_collision_s"] = _finite(result.time_to_at_fault_collision_s[0])
        row["time_to_ttc_infraction_s"] = _finite(result.time_to_ttc_infraction_s[0])
        return row

    def score_modes(self, scene: Scene, modes: np.ndarray, interval_s: float) -> np.ndarray:
        """PDMS ``(K,)`` of ``modes (K, N, 3)``, simulated and scored in one batch; each mode is scored as if
        it were driven (against the reference alone), so the driven plan's own mode gets its score."""
        return self._entry(scene).score(modes, interval_s=interval_s, explain=False).score

    def _entry(self, scene: Scene):
        """The scene's cache entry, read once for its plan and its modes (the runner passes both the same
        scene object)."""
        if self._last is None or self._last[0] is not scene:
            self._last = (scene, self.cache.get_scene(scene))
        return self._last[1]


def _finite(value) -> float | None:
    """Times are inf where nothing happened: written as empty (JSON and CSV cannot hold inf portably)."""
    value = float(value)
    return value if math.isfinite(value) else None


@dataclass(frozen=True)
class MetricCacheScorerFactory:
    """Picklable: each worker opens the cache (and its own handle on the scenes) itself."""

    source: Any
    cache_root: Path
    profile: str = DEFAULT_PROFILE

    def __call__(self) -> MetricCacheScorer:
        return MetricCacheScorer(self.source, self.cache_root, self.profile)


def default_scorer_factory(source, cache_root: Path | None = None, profile: str = DEFAULT_PROFILE):
    return MetricCacheScorerFactory(source, Path(cache_root) if cache_root else default_cache_dir(), profile)
