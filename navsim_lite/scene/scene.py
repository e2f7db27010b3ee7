"""`Scene` (privileged: map, boxes, human future) and `AgentInput` (what an agent may see).

An `AgentInput` holds copies of the history only: four 2 Hz ego statuses ending at the current frame,
the driving commands, and references to the history sensor frames. It keeps no reference to the
`Log` or `Scene` it came from, so an agent cannot reach the future through it.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np

from navsim_lite.geometry.se2 import absolute_to_relative, rotate_vectors
from navsim_lite.scene.ego import DrivingCommand, EgoStates, TrafficLights
from navsim_lite.scene.log import (
    FRAME_STRIDE,
    FUTURE_TICKS,
    HISTORY_TICKS,
    NUM_HISTORY_FRAMES,
    Log,
    LogMetadata,
    make_token,
    parse_token,
)
from navsim_lite.scene.map import Map
from navsim_lite.scene.tracks import Tracks
from navsim_lite.scene.vehicle import VehicleParameters


@dataclass(frozen=True, eq=False)
class EgoStatus:
    """NAVSIM's ``EgoStatus``: pose in the current frame's rear-axle coordinates, velocity and
    acceleration in the ego frame of that tick, one-hot driving command (left, straight, right, unknown)."""

    pose: np.ndarray  # (3,)
    velocity: np.ndarray  # (2,)
    acceleration: np.ndarray  # (2,)
    driving_command: np.ndarray  # (4,)


@dataclass(frozen=True)
class SensorRefs:
    """Where the history sensor frames of a token live; `navsim_lite.sensors` loads or renders them. The
    runner limits them to what the agent declares (`Agent.sensors`): which sensors, which history frames."""

    log_path: str | None
    log_name: str
    ticks: tuple[int, ...]  # history ticks, oldest first; the last is the current frame
    camera: bool = True
    lidar: bool = True
    frames: tuple[int, ...] | None = None  # the loadable positions in ``ticks`` (0 = oldest); None: all


@dataclass(frozen=True, eq=False)
class AgentInput:
    token: str
    timestamps_us: np.ndarray  # (4,)
    ego_statuses: tuple[EgoStatus, ...]  # oldest first; [-1] is the current frame
    sensors: SensorRefs | None = None

    @property
    def current(self) -> EgoStatus:
        return self.ego_statuses[-1]

    @property
    def command(self) -> DrivingCommand:
        return DrivingCommand(int(np.argmax(self.current.driving_command)))


@dataclass(eq=False)
class Scene:
    """A token's window of its log: ticks ``current_tick - 15 .. current_tick + 50`` (some may be missing
    at the log's ends only when built by hand)."""

    token: str
    log_name: str
    current_tick: int  # tick of the current frame in the log
    window_start: int  # tick of index 0 of the window arrays
    timestamps_us: np.ndarray  # (W,)
    map: Map
    ego: EgoStates  # (W,)
    tracks: Tracks  # (W, N) tracks valid somewhere in the window
    traffic_lights: TrafficLights
    route_roadblock_ids: tuple[str, ...]
    driving_command: np.ndarray  # (W,)
    metadata: LogMetadata
    vehicle: VehicleParameters
    log_path: str | None = field(default=None)

    @classmethod
    def from_log(cls, log: Log, token: str, log_path: str | None = None) -> Scene:
        log_name, tick = parse_token(token)
        if log_name != log.name:
            raise KeyError(f"token {token!r} is not from log {log.name!r}")
        if tick not in set(log.token_ticks()):
            raise KeyError(f"token {token!r}: tick {tick} is not a scene token of log {log.name!r}")
        start, stop = tick - HISTORY_TICKS, tick + FUTURE_TICKS + 1
        window = slice(start, stop)
        seen = log.tracks.valid[window].any(axis=0)
        return cls(
            token=token,
            log_name=log.name,
            current_tick=tick,
            window_start=start,
            timestamps_us=log.timestamps_us[window].copy(),
            map=log.map,
            ego=log.ego.select(window),
            tracks=log.tracks.select(window, np.flatnonzero(seen)),
            traffic_lights=log.traffic_lights.select(window),
            route_roadblock_ids=log.route_roadblock_ids,
            driving_command=log.driving_command[window].copy(),
            metadata=log.metadata,
            vehicle=log.vehicle,
            log_path=log_path,
        )

    @property
    def current_index(self) -> int:
        """Index of the current frame in the window arrays."""
        return self.current_tick - self.window_start

    @property
    def current_pose(self) -> np.ndarray:
        return self.ego.poses[self.current_index]

    def _window_index(self, tick_offset: int) -> int:
        index = self.current_index + tick_offset
        if not 0 <= index < len(self.timestamps_us):
            raise IndexError(f"scene {self.token}: tick offset {tick_offset} is outside the window")
        return index

    def ego_status(self, tick_offset: int = 0) -> EgoStatus:
        i = self._window_index(tick_offset)
        origin = self.current_pose
        return EgoStatus(
            pose=absolute_to_relative(origin, self.ego.poses[i]),
            velocity=np.array([self.ego.vx[i], self.ego.vy[i]]),
            acceleration=np.array([self.ego.ax[i], self.ego.ay[i]]),
            driving_command=DrivingCommand(int(self.driving_command[i])).one_hot(),
        )

    def agent_input(self, sensors=None) -> AgentInput:
        """What an agent sees of this token. ``sensors`` (an agent's `SensorConfig`) limits the sensor
        references to what it declares (none: they still say where the log is, for the feature cache, but
        allow no frame); default: all."""
        offsets = [-FRAME_STRIDE * k for k in reversed(range(NUM_HISTORY_FRAMES))]
        refs = SensorRefs(self.log_path, self.log_name, tuple(self.current_tick + o for o in offsets))
        if sensors is not None:
            frames = sensors.history_frames if sensors.needs_sensors else ()
            refs = replace(refs, camera=bool(sensors.cameras), lidar=sensors.lidar, frames=frames)
        return AgentInput(
            token=self.token,
            timestamps_us=np.array([self.timestamps_us[self._window_index(o)] for o in offsets]),
            ego_statuses=tuple(self.ego_status(o) for o in offsets),
            sensors=refs,
        )

    def future_trajectory(self, num_poses: int = 8, interval_s: float = 0.5) -> np.ndarray:
        """The human's future rear-axle poses ``(num_poses, 3)`` in the current ego frame, at
        ``interval_s`` steps after the current frame (NAVSIM's ``get_future_trajectory``)."""
        stride = round(interval_s * 10)
        indices = [self._window_index(stride * k) for k in range(1, num_poses + 1)]
        return absolute_to_relative(self.current_pose, self.ego.poses[indices])

    def history_trajectory(self) -> np.ndarray:
        """The four 2 Hz history poses ``(4, 3)`` (current frame last) in the current ego frame."""
        offsets = [-FRAME_STRIDE * k for k in reversed(range(NUM_HISTORY_FRAMES))]
        return absolute_to_relative(
            self.current_pose, self.ego.poses[[self._window_index(o) for o in offsets]]
        )

    def boxes_in_ego_frame(self, tick_offset: int = 0) -> tuple[np.ndarray, np.ndarray]:
        """Valid track boxes ``(M, 5)`` (x, y, heading, length, width) and their track indices at one tick,
        in the current ego frame."""
        i = self._window_index(tick_offset)
        idx = np.flatnonzero(self.tracks.valid[i])
        boxes = self.tracks.boxes(i)[idx]
        boxes[:, :3] = absolute_to_relative(self.current_pose, boxes[:, :3])
        return boxes, idx

    def velocity_in_ego_frame(self, tick_offset: int = 0) -> np.ndarray:
        i = self._window_index(tick_offset)
        v = np.stack([self.tracks.vx[i], self.tracks.vy[i]], axis=-1)
        return rotate_vectors(v, -self.current_pose[2])


__all__ = ["AgentInput", "EgoStatus", "Scene", "SensorRefs", "make_token"]
