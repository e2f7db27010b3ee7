"""A `Log`: one continuous 10 Hz recording with its map; scene tokens index into it."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

import numpy as np

from navsim_lite.errors import SceneLogError
from navsim_lite.scene.ego import EGO_FIELDS, EgoStates, TrafficLights
from navsim_lite.scene.map import Map
from navsim_lite.scene.tracks import TRACK_FIELDS, Tracks, TrackType
from navsim_lite.scene.vehicle import PACIFICA, VehicleParameters

TICK_US = 100_000  # logs are 10 Hz
FRAME_STRIDE = 5  # NAVSIM frames are 2 Hz: one every 5 ticks
NUM_HISTORY_FRAMES = 4  # current frame included: 1.5 s of history
NUM_FUTURE_FRAMES = 10  # 5 s of future
HISTORY_TICKS = (NUM_HISTORY_FRAMES - 1) * FRAME_STRIDE  # 15
FUTURE_TICKS = NUM_FUTURE_FRAMES * FRAME_STRIDE  # 50
TOKEN_SEPARATOR = "."
# Wall-clock time (Unix us) of timestamp 0 for logs whose source has no clock of its own (synthetic towns,
# CommonRoad and ScenarioNet files): 2026-01-01T00:00:00Z, so that Foxglove shows a date, not 1970.
DEFAULT_CLOCK_ORIGIN_US = 1_767_225_600 * 1_000_000


def make_token(log_name: str, tick: int) -> str:
    """Scene token of the frame at ``tick`` of ``log_name`` (e.g. ``town-000017.0035``)."""
    return f"{log_name}{TOKEN_SEPARATOR}{tick:04d}"


def parse_token(token: str) -> tuple[str, int]:
    """Inverse of `make_token`: (log name, tick)."""
    log_name, sep, tick = token.rpartition(TOKEN_SEPARATOR)
    if not sep or not tick.isdigit():
        raise ValueError(f"not a scene token: {token!r} (expected LOG{TOKEN_SEPARATOR}TICK)")
    return log_name, int(tick)


@dataclass
class LogMetadata:
    """Where a log came from; ``extra`` holds JSON-able details (sensor calibration, SUMO version...)."""

    source: str  # "synthetic", "commonroad", "scenarionet", "openscene", ...
    generator: str = ""
    generator_version: str = ""
    seed: int | None = None
    licence: str = ""
    extra: dict[str, Any] = field(default_factory=dict)
    # The MCAP file's times are timestamps_us + clock_origin_us: 0 where timestamps_us already are Unix
    # times (OpenScene). Not part of the scene: content digests and caches ignore it.
    clock_origin_us: int = DEFAULT_CLOCK_ORIGIN_US


@dataclass(eq=False)
class Log:
    name: str
    timestamps_us: np.ndarray  # (T,) int64, strictly increasing, 10 Hz
    map: Map
    ego: EgoStates
    tracks: Tracks
    traffic_lights: TrafficLights
    route_roadblock_ids: tuple[str, ...]
    driving_command: np.ndarray  # (T,) int8 DrivingCommand
    metadata: LogMetadata
    vehicle: VehicleParameters = PACIFICA

    def __post_init__(self):
        self.timestamps_us = np.asarray(self.timestamps_us, dtype=np.int64).reshape(-1)
        self.driving_command = np.asarray(self.driving_command, dtype=np.int8).reshape(-1)
        self.route_roadblock_ids = tuple(self.route_roadblock_ids)

    @property
    def num_ticks(self) -> int:
        return len(self.timestamps_us)

    def token_ticks(self) -> list[int]:
        """Ticks of the scene tokens: every 0.5 s with 1.5 s of history and 5 s of future inside the log."""
        return list(range(HISTORY_TICKS, self.num_ticks - FUTURE_TICKS, FRAME_STRIDE))

    def tokens(self) -> list[str]:
        return [make_token(self.name, tick) for tick in self.token_ticks()]

    def scene(self, token: str):
        """The privileged `Scene` of ``token`` (map, boxes, human history and future)."""
        from navsim_lite.scene.scene import Scene

        return Scene.from_log(self, token)

    def agent_input(self, token: str):
        return self.scene(token).agent_input()

    def validate(self, source: str | None = None, first_tick: int = 0) -> None:
        """Raise `SceneLogError` naming the field and the problem for any inconsistency. ``first_tick``:
        the tick in its file of this log's first one, where it is a window of a longer log, so that
        errors name the file's tick."""
        src = source or f"log {self.name!r}"
        t = self.num_ticks
        if t == 0:
            raise SceneLogError(src, "timestamps_us", "the log has no ticks")
        steps = np.diff(self.timestamps_us)
        if (steps == 0).any():
            i = int(np.flatnonzero(steps == 0)[0]) + 1
            raise SceneLogError(
                src,
                "timestamps_us",
                f"duplicate timestamp {int(self.timestamps_us[i])} at tick {first_tick + i}",
            )
        if (steps < 0).any():
            i = int(np.flatnonzero(steps < 0)[0]) + 1
            raise SceneLogError(
                src,
                "timestamps_us",
                f"timestamps not sorted: {int(self.timestamps_us[i])} at tick {first_tick + i}",
            )
        for name in EGO_FIELDS:
            values = getattr(self.ego, name)
            if values.shape != (t,):
                raise SceneLogError(src, f"ego.{name}", f"has shape {values.shape}, expected ({t},)")
            _check_finite(src, f"ego.{name}", values[:, None], first_tick)
        n = self.tracks.num_objects
        if len(self.tracks.types) != n:
            raise SceneLogError(src, "tracks.types", f"has {len(self.tracks.types)} entries for {n} tracks")
        if len(set(self.tracks.tokens.tolist())) != n:
            raise SceneLogError(src, "tracks.tokens", "track tokens are not unique")
        bad_types = set(self.tracks.types.tolist()) - {int(v) for v in TrackType}
        if bad_types:
            raise SceneLogError(src, "tracks.types", f"unknown track type {sorted(bad_types)[0]}")
        for name in (*TRACK_FIELDS, "valid"):
            values = getattr(self.tracks, name)
            if values.shape != (t, n):
                raise SceneLogError(src, f"tracks.{name}", f"has shape {values.shape}, expected ({t}, {n})")
        for name in TRACK_FIELDS:
            _check_finite(src, f"tracks.{name}", getattr(self.tracks, name), first_tick, self.tracks)
        if self.traffic_lights.states.shape != (t, len(self.traffic_lights.ids)):
            raise SceneLogError(
                src,
                "traffic_lights.states",
                f"has shape {self.traffic_lights.states.shape}, expected ({t}, {len(self.traffic_lights.ids)})",
            )
        if self.driving_command.shape != (t,):
            raise SceneLogError(
                src, "driving_command", f"has shape {self.driving_command.shape}, expected ({t},)"
            )
        if ((self.driving_command < 0) | (self.driving_command > 3)).any():
            raise SceneLogError(
                src, "driving_command", f"value {int(self.driving_command.max())} is not a DrivingCommand"
            )
        self.map.validate(src)
        for rb_id in self.route_roadblock_ids:
            if rb_id not in self.map.roadblocks:
                raise SceneLogError(
                    src, "route_roadblock_ids", f"roadblock {rb_id!r} is not defined in the map"
                )
        light_ids = set(self.traffic_lights.ids.tolist())
        for lane in self.map.lanes.values():
            if lane.traffic_light_id is not None and lane.traffic_light_id not in light_ids:
                raise SceneLogError(
                    src,
                    f"map lane {lane.id!r}.traffic_light_id",
                    f"traffic light {lane.traffic_light_id!r} is not defined",
                )


def _check_finite(
    source: str, where: str, values: np.ndarray, first_tick: int, tracks: Tracks | None = None
) -> None:
    """``values (T, N)``: per tick, the ego's one value or the tracks' (only the valid ones checked)."""
    bad = ~np.isfinite(values)
    if tracks is not None:
        bad &= tracks.valid
    if bad.any():
        tick, column = (int(i) for i in np.argwhere(bad)[0])
        track = "" if tracks is None else f" of track {str(tracks.tokens[column])!r}"
        raise SceneLogError(
            source,
            where,
            f"contains {values[tick, column]} (NaN or inf) at tick {first_tick + tick}{track}",
        )
