"""Rerun recordings (.rrd) of one token over time: the map, the logged objects, traffic lights and ego over
its history and 4 s future, the camera and LiDAR the agent saw, and every run's plan, simulated ego and
per-step scores, saved to a file (no viewer is started; open it with ``rerun FILE.rrd``).

Timelines: ``time`` (a duration, seconds from the current frame: negative over the history) and ``tick``
(the log's tick). Entity paths: ``world/...`` (3D, global frame, metres), ``camera``, and per run
``world/runs/LABEL/...`` (plan, simulated path and ego) and ``scores/LABEL/...`` (scalars), with the run's
label escaped as one entity path part."""

from __future__ import annotations

import math
import os
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from navsim_lite.errors import NavsimLiteError
from navsim_lite.geometry.boxes import ego_box
from navsim_lite.geometry.se2 import relative_to_absolute
from navsim_lite.scene import Scene
from navsim_lite.scene.ego import TrafficLightStatus
from navsim_lite.scene.map import AREA_LAYERS, MapLayer
from navsim_lite.scene.tracks import TrackType

HORIZON_S = 4.0  # NAVSIM's scored future
SIMULATION_INTERVAL_S = 0.1  # the simulator's step (41 states over 4 s)
PLAN_COLORS = [(31, 119, 180), (255, 127, 14), (44, 160, 44), (214, 39, 40), (148, 103, 189), (140, 86, 75)]
LIGHT_COLORS = {
    TrafficLightStatus.GREEN: (0, 200, 0),
    TrafficLightStatus.YELLOW: (230, 200, 0),
    TrafficLightStatus.RED: (220, 0, 0),
    TrafficLightStatus.UNKNOWN: (128, 128, 128),
}
TRACK_COLORS = {
    TrackType.VEHICLE: (70, 130, 230),
    TrackType.PEDESTRIAN: (230, 120, 30),
    TrackType.BICYCLE: (170, 60, 200),
}
STATIC_OBJECT_COLOR = (120, 120, 120)
AREA_COLORS = {
    MapLayer.CROSSWALK: (240, 240, 240),
    MapLayer.WALKWAYS: (150, 110, 80),
    MapLayer.STOP_LINE: (230, 30, 30),
    MapLayer.INTERSECTION: (90, 90, 140),
    MapLayer.CARPARK_AREA: (90, 140, 90),
    MapLayer.DRIVABLE_AREA: (100, 100, 100),
}


@dataclass(frozen=True, eq=False)
class RunTrace:
    """One run's part of a recording: its plan and, where it was simulated and scored, the simulated ego
    states, the per-step values of the terms that have them and the token's scores."""

    label: str
    plan: np.ndarray  # (N, 3) rear-axle poses in the current ego frame, at interval_s steps
    interval_s: float = 0.5
    states: np.ndarray | None = None  # (T, 11) simulated, global frame, every SIMULATION_INTERVAL_S
    step_values: Mapping[str, np.ndarray] = field(default_factory=dict)  # term -> (T,) in [0, 1]
    scores: Mapping[str, float | None] = field(default_factory=dict)  # the token's sub-scores and score
    explanations: Sequence[tuple[float, str]] = ()  # (seconds from the current frame, message)
    note: str = ""  # what the reader should know (e.g. the re-scored score differs from the run's)


def trace_run(label: str, plan: np.ndarray, interval_s: float, entry, row: Mapping[str, Any]) -> RunTrace:
    """Simulate and score ``plan`` against the token's metric cache ``entry`` (PDMS, as eval scored it),
    keeping the simulated states and per-step values; ``row`` is the run's scores.csv row, whose scores
    are the ones shown (a re-score that disagrees, e.g. after a scorer change, is noted)."""
    from navsim_lite.evaluation.results import SUB_SCORES
    from navsim_lite.metrics.ego_area import NON_DRIVABLE_AREA, ONCOMING_TRAFFIC

    result = entry.score(np.asarray(plan, dtype=np.float64), interval_s)
    states = result.simulated_states[0]
    seconds = np.arange(len(states)) * SIMULATION_INTERVAL_S
    areas = result.ego_areas[0]

    def until(time_s: float, value: float) -> np.ndarray:
        """1 before an infraction at ``time_s`` (inf: none), the term's value from then on."""
        return np.where(seconds < time_s, 1.0, value)

    step_values = {
        "no_at_fault_collisions": until(
            result.time_to_at_fault_collision_s[0], result.no_at_fault_collisions[0]
        ),
        "drivable_area_compliance": 1.0 - areas[:, NON_DRIVABLE_AREA],
        "driving_direction_compliance": 1.0 - areas[:, ONCOMING_TRAFFIC],
        "time_to_collision_within_bound": until(
            result.time_to_ttc_infraction_s[0], result.time_to_collision_within_bound[0]
        ),
    }
    scores = {name: row.get(name) for name in (*SUB_SCORES, "score")}
    rescored = float(result.score[0])
    logged = row.get("score")
    note = ""
    if logged is None or not math.isclose(rescored, logged, rel_tol=0.0, abs_tol=1e-9):
        note = f"re-scored PDMS {rescored:.6f} differs from the run's {logged} (another scorer or cache?)"
    explanations = [
        (0.0 if e.time_s is None else float(e.time_s), f"{e.metric}: {e.message}")
        for e in result.explanations[0]
    ]
    return RunTrace(label, np.asarray(plan), interval_s, states, step_values, scores, explanations, note)


def record_token(
    scene: Scene,
    runs: Sequence[RunTrace],
    path: Path,
    sensor_frames: Sequence = (),
    application_id: str = "navsim-lite",
) -> Path:
    """Write ``path`` (.rrd) atomically: the scene over its history and 4 s future, ``sensor_frames``
    (`navsim_lite.sensors.SensorFrame` of the agent's history ticks) and every run's trace."""
    try:
        import rerun as rr
    except ImportError:
        raise NavsimLiteError(
            "rerun recordings need the optional rerun-sdk: pip install 'navsim-lite[recording]'"
        ) from None

    path = Path(path)
    # rerun creates the file itself (with the permissions a plain open gives); beside the target, so that
    # os.replace moves it into place in one step
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        stream = rr.RecordingStream(application_id, recording_id=scene.token, send_properties=False)
        stream.set_log_time_enabled(False)  # the file depends on the token and runs only, not on when
        stream.set_log_tick_enabled(False)
        stream.save(tmp)
    except (OSError, RuntimeError) as error:  # rerun reports a file it cannot create as RuntimeError
        raise NavsimLiteError(f"--out {path}: cannot write there ({error})") from None
    try:
        _SceneWriter(rr, stream, scene).write(runs, sensor_frames)
        stream.flush()
        stream.disconnect()  # closes the file and writes its footer
        os.replace(tmp, path)
    except OSError as error:
        raise NavsimLiteError(f"--out {path}: writing the recording failed ({error})") from None
    finally:
        tmp.unlink(missing_ok=True)
    return path


class _SceneWriter:
    """Logs one scene and its runs into an open recording stream."""

    def __init__(self, rr, stream, scene: Scene):
        self.rr, self.stream, self.scene = rr, stream, scene
        times_s = (scene.timestamps_us - scene.timestamps_us[scene.current_index]) / 1e6
        last = int(np.searchsorted(times_s, HORIZON_S + 1e-6)) - 1
        self.indices = range(0, last + 1)  # window indices: the history, the current frame, 4 s of future
        self.times_s = times_s
        self.tick_s = float(np.median(np.diff(times_s))) if len(times_s) > 1 else SIMULATION_INTERVAL_S

    def write(self, runs: Sequence[RunTrace], sensor_frames: Sequence) -> None:
        self._map()
        self._logged_future()
        self._annotations()
        for index in self.indices:
            self._at_index(index)
            self._objects(index)
            self._ego(index)
            self._lights(index)
        self._sensors(sensor_frames)
        for i, run in enumerate(runs):
            self._run(run, PLAN_COLORS[i % len(PLAN_COLORS)])

    # --- time ----------------------------------------------------------------------------------------
    def _at_index(self, index: int) -> None:
        self.stream.set_time("time", duration=float(self.times_s[index]))
        self.stream.set_time("tick", sequence=self.scene.window_start + index)

    def _at_seconds(self, seconds: float) -> None:
        """A time after the current frame that may fall between the log's ticks (the nearest tick)."""
        self.stream.set_time("time", duration=seconds)
        self.stream.set_time("tick", sequence=self.scene.current_tick + round(seconds / self.tick_s))

    # --- the scene -----------------------------------------------------------------------------------
    def _map(self) -> None:
        scene = self.scene
        lanes = list(scene.map.lanes.values())
        if lanes:
            self._static_strips(
                "world/map/lanes", [_closed(lane.polygon.exterior) for lane in lanes], 0.05, (150, 150, 150)
            )
            self._static_strips(
                "world/map/centerlines", [lane.centerline for lane in lanes], 0.03, (200, 200, 120)
            )
        roadblocks = list(scene.map.roadblocks.values())
        if roadblocks:
            self._static_strips(
                "world/map/roadblocks", [_closed(b.polygon.exterior) for b in roadblocks], 0.08, (90, 90, 90)
            )
        for layer in AREA_LAYERS:
            areas = [a for a in scene.map.areas.values() if a.layer == layer]
            if areas:
                self._static_strips(
                    f"world/map/{layer.value.lower()}",
                    [_closed(a.polygon.exterior) for a in areas],
                    0.06,
                    AREA_COLORS[layer],
                )

    def _static_strips(self, entity: str, strips: list[np.ndarray], radius: float, color) -> None:
        self.stream.log(
            entity,
            self.rr.LineStrips3D([_lifted(s) for s in strips], radii=radius, colors=color),
            static=True,
        )

    def _logged_future(self) -> None:
        """The human's logged rear-axle path from the current frame over the 4 s horizon."""
        future = self.scene.ego.poses[self.scene.current_index : self.indices[-1] + 1]
        self.stream.log(
            "world/human_log",
            self.rr.LineStrips3D(
                [_lifted(future[:, :2])], radii=0.12, colors=(0, 0, 0), labels=["human log"]
            ),
            static=True,
        )

    def _annotations(self) -> None:
        rr = self.rr
        infos = [
            rr.AnnotationInfo(id=int(t), label=t.name, color=TRACK_COLORS.get(t, STATIC_OBJECT_COLOR))
            for t in TrackType
        ]
        self.stream.log("world/objects", rr.AnnotationContext(infos), static=True)

    def _objects(self, index: int) -> None:
        tracks = self.scene.tracks
        present = np.flatnonzero(tracks.valid[index])
        boxes = tracks.boxes(index)[present]
        heights = tracks.height[index, present]
        self.stream.log(
            "world/objects",
            self.rr.Boxes3D(
                centers=np.column_stack([boxes[:, :2], heights / 2]),
                half_sizes=np.column_stack([boxes[:, 3] / 2, boxes[:, 4] / 2, heights / 2]),
                quaternions=_yaw_quaternions(boxes[:, 2]),
                class_ids=tracks.types[present].astype(np.uint16),
                labels=[str(t) for t in tracks.tokens[present]],
            ),
        )

    def _ego(self, index: int) -> None:
        self._ego_box("world/ego", self.scene.ego.poses[index], (220, 0, 0), "ego")

    def _ego_box(self, entity: str, pose: np.ndarray, color, label: str) -> None:
        vehicle = self.scene.vehicle
        box = ego_box(pose, vehicle)
        self.stream.log(
            entity,
            self.rr.Boxes3D(
                centers=[[box[0], box[1], vehicle.height / 2]],
                half_sizes=[[box[3] / 2, box[4] / 2, vehicle.height / 2]],
                quaternions=_yaw_quaternions(box[2:3]),
                colors=color,
                labels=[label],
            ),
        )

    def _lights(self, index: int) -> None:
        """Each signal's state on the centerlines of the lane connectors it controls."""
        lights = self.scene.traffic_lights
        if not len(lights.ids):
            return
        strips, colors, labels = [], [], []
        for lane in self.scene.map.lanes.values():
            if lane.traffic_light_id is None:
                continue
            status = lights.status(index, lane.traffic_light_id)
            strips.append(_lifted(lane.centerline, 0.05))
            colors.append(LIGHT_COLORS[status])
            labels.append(f"{lane.traffic_light_id} {status.name}")
        if strips:
            self.stream.log(
                "world/traffic_lights", self.rr.LineStrips3D(strips, radii=0.25, colors=colors, labels=labels)
            )

    def _sensors(self, frames: Sequence) -> None:
        """The camera image and the LiDAR sweep (in the global frame) at the ticks the agent saw them; the
        last sweep is cleared after the current frame, since nothing senses the future."""
        rr = self.rr
        for frame in frames:
            index = frame.tick - self.scene.window_start
            self._at_index(index)
            if frame.camera is not None:
                self.stream.log("camera", rr.Image(frame.camera.image))
            if frame.lidar is not None:
                pose = self.scene.ego.poses[index]
                xy = relative_to_absolute(
                    pose, np.column_stack([frame.lidar.xyz[:, :2], np.zeros(len(frame.lidar))])
                )
                grey = frame.lidar.intensity.astype(np.uint8)
                self.stream.log(
                    "world/lidar",
                    rr.Points3D(
                        np.column_stack([xy[:, :2], frame.lidar.xyz[:, 2]]),
                        radii=0.04,
                        colors=np.column_stack([grey, grey, np.full_like(grey, 255)]),
                    ),
                )
        if frames and self.scene.current_index + 1 < len(self.times_s):
            self._at_index(self.scene.current_index + 1)
            self.stream.log("world/lidar", rr.Clear(recursive=False))

    # --- the runs ------------------------------------------------------------------------------------
    def _run(self, run: RunTrace, color) -> None:
        rr, stream = self.rr, self.stream
        part = rr.escape_entity_path_part(run.label)
        origin = self.scene.current_pose
        plan = relative_to_absolute(origin, np.asarray(run.plan, dtype=np.float64))
        stream.log(
            f"world/runs/{part}/plan",
            rr.LineStrips3D(
                [_lifted(np.vstack([origin[:2], plan[:, :2]]), 0.1)],
                radii=0.15,
                colors=color,
                labels=[run.label],
            ),
            rr.Points3D(_lifted(plan[:, :2], 0.1), radii=0.3, colors=color),
            static=True,
        )
        lines = [f"# {run.label}", ""]
        lines += [
            f"- {name}: {'n/a' if value is None else f'{value:.4f}'}" for name, value in run.scores.items()
        ]
        lines += [f"- at {t:g} s: {message}" for t, message in run.explanations]
        lines += [f"\n{run.note}"] if run.note else []
        stream.log(
            f"scores/{part}/summary",
            rr.TextDocument("\n".join(lines), media_type="text/markdown"),
            static=True,
        )
        self._at_index(self.scene.current_index)
        for name, value in run.scores.items():
            if value is not None:
                stream.log(f"scores/{part}/token/{name}", rr.Scalars(float(value)))
        for seconds, message in run.explanations:
            self._at_seconds(seconds)
            stream.log(f"scores/{part}/explanations", rr.TextLog(message, level="WARN"))
        if run.states is None:
            return
        states = np.asarray(run.states)
        stream.log(
            f"world/runs/{part}/simulated",
            rr.LineStrips3D([_lifted(states[:, :2], 0.12)], radii=0.08, colors=color),
            static=True,
        )
        for step, state in enumerate(states):
            self._at_seconds(step * SIMULATION_INTERVAL_S)
            self._ego_box(f"world/runs/{part}/ego", state[:3], color, run.label)
            stream.log(f"scores/{part}/speed_mps", rr.Scalars(float(state[3])))
            for name, values in run.step_values.items():
                stream.log(f"scores/{part}/steps/{name}", rr.Scalars(float(values[step])))


def _closed(corners: np.ndarray) -> np.ndarray:
    return np.concatenate([corners, corners[..., :1, :]], axis=-2)


def _lifted(xy: np.ndarray, z: float = 0.0) -> np.ndarray:
    """2D map points ``(N, 2)`` as 3D points ``(N, 3)`` at height ``z``."""
    xy = np.asarray(xy, dtype=np.float64)
    return np.column_stack([xy[:, :2], np.full(len(xy), z)])


def _yaw_quaternions(headings: np.ndarray) -> np.ndarray:
    """Rotations about +z by ``headings`` as quaternions ``(N, 4)`` (x, y, z, w)."""
    half = np.asarray(headings, dtype=np.float64) / 2
    return np.column_stack([np.zeros_like(half), np.zeros_like(half), np.sin(half), np.cos(half)])
