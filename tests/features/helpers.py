"""Tiny scene folders on disk and cheap builders with call counters, for the feature and cache tests."""

from __future__ import annotations

from pathlib import Path
from typing import ClassVar

import numpy as np

from navsim_lite.agent import FeatureBuilder, TargetBuilder
from navsim_lite.scene import TrackType
from tests.fixtures.roads import car, log_on_map, walkway_road_map

SPLIT = "train"
NUM_TICKS = 80  # 3 tokens per log


def scene_objects() -> list[tuple]:
    """A car ahead in the ego lane, a pedestrian on the left walkway and a cone on the right."""
    return [
        car("car-ahead", 10.0, 0.0),
        ("walker", TrackType.PEDESTRIAN, 5.0, 5.0, 0.0, 0.6, 0.6, 1.8),
        ("cone", TrackType.TRAFFIC_CONE, 20.0, -3.0, 0.0, 0.4, 0.4, 0.7),
    ]


def write_scene_dir(root: Path, names=("road-a", "road-b")) -> Path:
    """Logs ``names`` on the sensor tests' straight road (the ego at the origin, heading +x, driving at
    2 m/s), all of their tokens in split ``train``."""
    from navsim_lite.io import SceneSet, write_log

    scene_set = SceneSet.create(root)
    tokens: list[str] = []
    for index, name in enumerate(names):
        log = log_on_map(
            walkway_road_map(), (0.0, 0.0, 0.0), 2.0 + index, scene_objects(), name=name, num_ticks=NUM_TICKS
        )
        scene_set.add_log(name, write_log(log, root / f"{name}.mcap"))
        tokens += log.tokens()
    scene_set.set_split(SPLIT, tokens)
    scene_set.write_index()
    return root


class CountingSpeed(FeatureBuilder):
    """``speed (3,) float32`` = (vx, vy, 0.1): 0.1 keeps the shard in float32. Counts its calls."""

    name: ClassVar[str] = "counting_speed"
    calls: ClassVar[int] = 0

    def compute_features(self, agent_input):
        CountingSpeed.calls += 1  # on the base class, so subclasses count there too
        velocity = agent_input.current.velocity
        return {"speed": np.array([velocity[0], velocity[1], 0.1], dtype=np.float32)}


class CountingSpeedV2(CountingSpeed):
    version: ClassVar[int] = 2


class WiderSpeed(CountingSpeed):
    """The same name and version as `CountingSpeed`, but a (4,) array: must be refused."""

    def compute_features(self, agent_input):
        return {"speed": np.zeros(4, dtype=np.float32)}


class RenamedKeySpeed(CountingSpeed):
    def compute_features(self, agent_input):
        return {"velocity": np.zeros(3, dtype=np.float32)}


class HalvesTarget(TargetBuilder):
    """``halves (2,) float32`` values exactly representable in float16, and ``flags (2,) uint8``."""

    name: ClassVar[str] = "halves"

    def compute_targets(self, scene):
        return {
            "halves": np.array([scene.current_tick / 2.0, -0.5], dtype=np.float32),
            "flags": np.array([1, scene.current_tick % 2], dtype=np.uint8),
        }
