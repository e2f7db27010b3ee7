"""NAVSIM / OpenScene log pickles (``navsim_logs/<split>/<log>.pkl``) -> one 10 Hz `Log` per file.

The format, as NAVSIM users have it on disk: a list of 2 Hz frame dicts with ``token``,
``timestamp`` (us), ``log_name``, ``map_location``, ``ego2global_translation`` (3,),
``ego2global_rotation`` (quaternion w, x, y, z), ``ego_dynamic_state`` [vx, vy, ax, ay] (ego frame),
``driving_command`` (4,) one-hot, ``traffic_lights`` [(lane connector id, is red)], ``roadblock_ids``
and ``anns`` with ``gt_boxes`` (N, 7) [x, y, z, length, width, height, yaw] in the ego frame,
``gt_names``, ``gt_velocity_3d`` (N, 3) in the ego frame and ``track_tokens``.

The frames are linearly interpolated to 10 Hz (headings unwrapped). The pickles carry no map (they
name a nuPlan map by ``map_location``), so every token is dropped by the coverage check with the
reason "no map" until a map is supplied: the log still converts, for replay and sensors.
Loaded with the restricted unpickler: builtins and numpy arrays only.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from navsim_lite.errors import SceneLogError
from navsim_lite.geometry.se2 import rotate_vectors, wrap_angle
from navsim_lite.scene import PACIFICA as _PACIFICA
from navsim_lite.scene import (
    TICK_US,
    DrivingCommand,
    EgoStates,
    Log,
    LogMetadata,
    Map,
    Tracks,
    TrackType,
    TrafficLights,
    TrafficLightStatus,
)
from navsim_lite.scenes.importers.convert import (
    MAX_STEERING,
    MIN_HEADING_SPEED,
    ImportedLog,
    covered_tokens,
    safe_log_name,
)
from navsim_lite.scenes.importers.mapping import MapIndex
from navsim_lite.scenes.importers.safe_pickle import load_pickle

FRAME_US = 500_000  # OpenScene frames are 2 Hz
FRAME_TOLERANCE_US = 50_000  # recorded frame spacing jitters by a few milliseconds
TRACK_TYPES = {
    "vehicle": TrackType.VEHICLE,
    "pedestrian": TrackType.PEDESTRIAN,
    "bicycle": TrackType.BICYCLE,
    "traffic_cone": TrackType.TRAFFIC_CONE,
    "barrier": TrackType.BARRIER,
    "czone_sign": TrackType.CZONE_SIGN,
    "generic_object": TrackType.GENERIC_OBJECT,
}
FRAME_KEYS = (
    "token",
    "timestamp",
    "log_name",
    "ego2global_translation",
    "ego2global_rotation",
    "ego_dynamic_state",
    "driving_command",
    "anns",
)
ANNOTATION_KEYS = ("gt_boxes", "gt_names", "gt_velocity_3d", "track_tokens")


def yaw_of_quaternion(q: np.ndarray) -> float:
    w, x, y, z = (float(v) for v in q)
    return float(np.arctan2(2.0 * (w * z + x * y), 1.0 - 2.0 * (y * y + z * z)))


def _frames(source: str, data) -> list[dict]:
    if not isinstance(data, list) or not data:
        raise SceneLogError(
            source,
            "log",
            f"is a {type(data).__name__} of length {len(data) if hasattr(data, '__len__') else '?'}, expected a non-empty list of frame dicts",
        )
    for i, frame in enumerate(data):
        if not isinstance(frame, dict):
            raise SceneLogError(source, f"frame[{i}]", f"is a {type(frame).__name__}, expected a dict")
        for key in FRAME_KEYS:
            if key not in frame:
                raise SceneLogError(source, f"frame[{i}]", f"missing key {key!r}")
        for key in ANNOTATION_KEYS:
            if key not in frame["anns"]:
                raise SceneLogError(source, f"frame[{i}].anns", f"missing key {key!r}")
    frames = sorted(data, key=lambda f: int(f["timestamp"]))
    steps = np.diff([int(f["timestamp"]) for f in frames])
    bad = np.flatnonzero(np.abs(steps - FRAME_US) > FRAME_TOLERANCE_US)
    if len(bad):
        i = int(bad[0]) + 1
        raise SceneLogError(
            source,
            f"frame[{i}].timestamp",
            f"is {int(steps[i - 1])} us after the previous frame, expected {FRAME_US} (2 Hz)",
        )
    return frames


def import_file(path: str | Path, max_egos: int | None = None) -> list[ImportedLog]:
    """One log per pickle (``max_egos`` is accepted for a uniform importer API: the ego is the
    recording vehicle)."""
    path = Path(path)
    source = str(path)
    frames = _frames(source, load_pickle(path))
    num_frames = len(frames)
    frame_ticks = np.arange(num_frames) * (FRAME_US // TICK_US)
    ticks = np.arange(frame_ticks[-1] + 1)
    fraction = ticks / (FRAME_US // TICK_US)  # position of each tick in frame units

    pose = np.array(
        [
            [
                *np.asarray(f["ego2global_translation"], np.float64)[:2],
                yaw_of_quaternion(np.asarray(f["ego2global_rotation"])),
            ]
            for f in frames
        ]
    )
    dynamic = np.array([np.asarray(f["ego_dynamic_state"], np.float64)[:4] for f in frames])
    if not np.isfinite(pose).all() or not np.isfinite(dynamic).all():
        raise SceneLogError(source, "frame ego pose / ego_dynamic_state", "contains NaN or inf")
    heading = wrap_angle(np.interp(fraction, np.arange(num_frames), np.unwrap(pose[:, 2])))
    interp = [np.interp(fraction, np.arange(num_frames), column) for column in (*pose[:, :2].T, *dynamic.T)]
    yaw_rate = np.gradient(np.unwrap(heading), TICK_US * 1e-6)
    speed = np.maximum(np.abs(interp[2]), MIN_HEADING_SPEED)
    ego = EgoStates(
        x=interp[0],
        y=interp[1],
        heading=heading,
        vx=interp[2],
        vy=interp[3],
        ax=interp[4],
        ay=interp[5],
        yaw_rate=yaw_rate,
        steering=np.clip(np.arctan(_PACIFICA.wheel_base * yaw_rate / speed), -MAX_STEERING, MAX_STEERING),
    )
    previous_frame = np.minimum(ticks // (FRAME_US // TICK_US), num_frames - 1)
    commands = np.array(
        [_command(source, i, frames[i]["driving_command"]) for i in range(num_frames)], np.int8
    )
    log_name = str(frames[0]["log_name"])
    log = Log(
        name=safe_log_name(log_name),
        timestamps_us=int(frames[0]["timestamp"]) + ticks * TICK_US,
        map=Map(name=str(frames[0].get("map_location", ""))),
        ego=ego,
        tracks=_tracks(source, frames, pose, fraction),
        traffic_lights=_traffic_lights(frames, previous_frame),
        route_roadblock_ids=(),
        driving_command=commands[previous_frame],
        metadata=LogMetadata(
            source="openscene",
            generator="NAVSIM/OpenScene log pickle",
            clock_origin_us=0,  # its timestamps are Unix times already
            extra={
                "file": path.name,
                "log_name": log_name,
                "map_location": str(frames[0].get("map_location", "")),
                "frame_tokens": [str(f["token"]) for f in frames],
                "roadblock_ids": sorted({str(r) for f in frames for r in f.get("roadblock_ids", [])}),
            },
        ),
    )
    log.validate(source)
    tokens, dropped = covered_tokens(log, MapIndex(log.map), [None] * log.num_ticks)
    return [ImportedLog(log, tokens, dropped)]


def _command(source: str, i: int, one_hot) -> int:
    vec = np.asarray(one_hot, dtype=np.float64).reshape(-1)
    if vec.shape != (4,):
        raise SceneLogError(
            source, f"frame[{i}].driving_command", f"has shape {vec.shape}, expected (4,) one-hot"
        )
    return int(np.argmax(vec)) if vec.max() > 0 else int(DrivingCommand.UNKNOWN)


def _tracks(source: str, frames: list[dict], pose: np.ndarray, fraction: np.ndarray) -> Tracks:
    """Boxes made global per frame, then interpolated between consecutive frames that both see a track."""
    per_frame: list[dict[str, tuple[np.ndarray, str]]] = []
    for i, frame in enumerate(frames):
        anns = frame["anns"]
        boxes = np.asarray(anns["gt_boxes"], dtype=np.float64).reshape(-1, 7)
        velocity = np.asarray(anns["gt_velocity_3d"], dtype=np.float64).reshape(-1, 3)
        names, tokens = list(anns["gt_names"]), [str(t) for t in anns["track_tokens"]]
        if not (len(boxes) == len(velocity) == len(names) == len(tokens)):
            raise SceneLogError(
                source,
                f"frame[{i}].anns",
                f"{len(boxes)} boxes, {len(velocity)} velocities, {len(names)} names, {len(tokens)} track tokens",
            )
        centre = rotate_vectors(boxes[:, :2], pose[i, 2]) + pose[i, :2]
        v = rotate_vectors(velocity[:, :2], pose[i, 2])
        row = {}
        for k, token in enumerate(tokens):
            if names[k] not in TRACK_TYPES:
                raise SceneLogError(
                    source,
                    f"frame[{i}].anns.gt_names[{k}]",
                    f"{names[k]!r} is not one of {sorted(TRACK_TYPES)}",
                )
            state = np.array(
                [centre[k, 0], centre[k, 1], boxes[k, 6] + pose[i, 2], v[k, 0], v[k, 1], *boxes[k, 3:6]]
            )
            row[token] = (state, names[k])
        per_frame.append(row)
    track_ids = sorted({token for row in per_frame for token in row})
    t, n = len(fraction), len(track_ids)
    values = np.zeros((t, n, 8))
    valid = np.zeros((t, n), dtype=bool)
    types = np.zeros(n, dtype=np.int8)
    stride = FRAME_US // TICK_US
    for j, token in enumerate(track_ids):
        for i, row in enumerate(per_frame):
            if token not in row:
                continue
            state, name = row[token]
            types[j] = TRACK_TYPES[name]
            values[i * stride, j], valid[i * stride, j] = state, True
            nxt = per_frame[i + 1].get(token) if i + 1 < len(per_frame) else None
            if nxt is None:
                continue
            w = (np.arange(1, stride) / stride)[:, None]
            delta = nxt[0] - state
            delta[2] = wrap_angle(delta[2])
            values[i * stride + 1 : (i + 1) * stride, j] = state + w * delta
            valid[i * stride + 1 : (i + 1) * stride, j] = True
    values[..., 2] = wrap_angle(values[..., 2])
    names = ("x", "y", "heading", "vx", "vy", "length", "width", "height")
    return Tracks(
        tokens=np.array(track_ids, dtype=str),
        types=types,
        valid=valid,
        **{name: values[..., k] for k, name in enumerate(names)},
    )


def _traffic_lights(frames: list[dict], previous_frame: np.ndarray) -> TrafficLights:
    ids = sorted({str(light[0]) for f in frames for light in f.get("traffic_lights", [])})
    states = np.full((len(frames), len(ids)), int(TrafficLightStatus.UNKNOWN), dtype=np.int8)
    column = {light_id: k for k, light_id in enumerate(ids)}
    for i, frame in enumerate(frames):
        for light_id, is_red in frame.get("traffic_lights", []):
            states[i, column[str(light_id)]] = TrafficLightStatus.RED if is_red else TrafficLightStatus.GREEN
    return TrafficLights(np.array(ids, dtype=str), states[previous_frame])
