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
HUMAN_POSES, HUMAN_INTERVAL_S = 8, 0.5  # the human plan of the v2 penalty filter: the 4 s logged future


@dataclass(frozen=True)
class ScoringProfile:
    """What ``eval --profile`` names: the simulation profile (which also keys the metric cache) and the
    score, PDMS (NAVSIM v1.1) or EPDMS (NAVSIM v2: TLC, LK, HC, EC and the human penalty filter)."""

    simulation: str
    version: str  # "v1" (PDMS) or "v2" (EPDMS)

    @property
    def score_name(self) -> str:
        return "epdms" if self.version == "v2" else "pdms"


SCORING_PROFILES = {
    "navsim-v1.1": ScoringProfile("navsim-v1.1", "v1"),
    "corrected": ScoringProfile("corrected", "v1"),
    "navsim-v2": ScoringProfile("navsim-v1.1", "v2"),
}


def scoring_profile(name: str) -> ScoringProfile:
    from navsim_lite.errors import InputError

    if name not in SCORING_PROFILES:
        raise InputError(f"--profile {name!r}: expected one of {', '.join(SCORING_PROFILES)}")
    return SCORING_PROFILES[name]


def default_cache_dir() -> Path:
    """``$NAVSIM_LITE_CACHE/metric_cache``, else ``~/.cache/navsim-lite/metric_cache``."""
    root = os.environ.get("NAVSIM_LITE_CACHE")
    return (Path(root) if root else Path.home() / ".cache" / "navsim-lite") / "metric_cache"


class MetricCacheScorer:
    """Scores a plan against the token's cache entry; the row holds NAVSIM's columns and the scorer's
    explanation columns."""

    def __init__(self, source, cache_root: Path, profile: str = DEFAULT_PROFILE):
        from navsim_lite.cache.metric_cache import MetricCache, code_version

        self.scoring = scoring_profile(profile)
        self.cache = MetricCache(cache_root, source, self.scoring.simulation)
        self.profile = profile
        self.version = code_version()
        self._last: tuple[Scene, Any, dict[str, float] | None] | None = None

    def score(self, scene: Scene, trajectory: Trajectory) -> dict[str, Any]:
        entry, human = self._entry(scene)
        result = entry.score(
            trajectory.poses, trajectory.interval_s, version=self.scoring.version, human=human
        )
        # EPDMS's EC is NaN where there is no previous frame's plan to compare with: written as empty
        row = {k: _finite(v) if type(v) is float else v for k, v in result.rows()[0].items()}
        reason = row.pop("reason", None)
        if reason:
            row["error"] = f"plan rejected by the scorer: {reason}"
        row["explanation"] = " | ".join(f"{e.metric}: {e.message}" for e in result.explanations[0])
        row["progress_m"] = float(result.progress_raw_m[0])
        if result.reference is not None:
            row["reference_progress_m"] = float(result.reference.progress_raw_m[0])
        row["time_to_at_fault_collision_s"] = _time_s(result.time_to_at_fault_collision_s[0])
        row["time_to_ttc_infraction_s"] = _time_s(result.time_to_ttc_infraction_s[0])
        row["clearance_m"] = _finite(result.clearance_m[0])
        row["closest_approach"] = result.closest_approach(0) or ""
        return row

    def score_modes(self, scene: Scene, modes: np.ndarray, interval_s: float) -> np.ndarray:
        """PDMS ``(K,)`` of ``modes (K, N, 3)``, simulated and scored in one batch; each mode is scored as if
        it were driven (against the reference alone), so the driven plan's own mode gets its score."""
        entry, human = self._entry(scene)
        return entry.score(modes, interval_s, explain=False, version=self.scoring.version, human=human).score

    def _entry(self, scene: Scene):
        """The scene's cache entry and, for EPDMS, the human's sub-scores that the penalty filter reads;
        computed once for a token's plan and its modes (the runner passes both the same scene object)."""
        if self._last is None or self._last[0] is not scene:
            entry = self.cache.get_scene(scene)
            human = self._human_scores(scene, entry) if self.scoring.version == "v2" else None
            self._last = (scene, entry, human)
        return self._last[1], self._last[2]

    def _human_scores(self, scene: Scene, entry) -> dict[str, float]:
        """NAVSIM v2's human penalty filter input (pdm-score.md §3.10): the logged future, simulated and
        scored alone; the agent's sub-score becomes 1 wherever the human's is exactly 0."""
        from navsim_lite.scoring import V2_COLUMNS

        result = entry.score(
            scene.future_trajectory(HUMAN_POSES, HUMAN_INTERVAL_S), HUMAN_INTERVAL_S,
            explain=False, version="v2", alone=True,
        )  # fmt: skip
        return {name: float(getattr(result, name)[0]) for name in V2_COLUMNS if name != "score"}


def _finite(value) -> float | None:
    """Times are inf where nothing happened: written as empty (JSON and CSV cannot hold inf portably)."""
    value = float(value)
    return value if math.isfinite(value) else None


def _time_s(value) -> float | None:
    """A time on the scorer's 0.1 s grid (step * 0.1), as the decimal it is: 2.8, not 2.8000000000000003."""
    value = _finite(value)
    return None if value is None else round(value, 6)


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
