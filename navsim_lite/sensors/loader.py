"""`load_sensors`: the camera images and LiDAR sweeps of an agent's history ticks.

Stored frames (logs written with ``--sensors``) are read from the log's sensor channels; a tick without
one is rendered on demand from the log's geometry and, with a cache directory, kept on disk. Rendering
is deterministic, so stored, cached and fresh frames of a tick agree. Only the ticks listed in the
`SensorRefs` (the history, current frame last) can be loaded: never a future tick.
"""

from __future__ import annotations

import hashlib
import json
import os
import weakref
from collections import OrderedDict
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from navsim_lite.errors import InputError
from navsim_lite.scene.log import FRAME_STRIDE, Log
from navsim_lite.scene.scene import AgentInput, SensorRefs
from navsim_lite.sensors.camera import CameraFrame
from navsim_lite.sensors.lidar import LidarPoints
from navsim_lite.sensors.messages import (
    camera_calibration_message,
    camera_to_message,
    camera_transform_message,
    lidar_to_message,
    message_to_camera,
    message_to_lidar,
)
from navsim_lite.sensors.render import SensorFrame, SensorRenderer, attach_calibration

RENDER_VERSION = 1  # bump whenever rendering changes a pixel or a point: it invalidates disk caches
CACHE_ENV = "NAVSIM_LITE_SENSOR_CACHE"
_MAX_OPEN_LOGS = 2

_open_logs: OrderedDict[tuple, Log] = OrderedDict()  # by (path, mtime, size), least recently used first
_renderers: weakref.WeakKeyDictionary[Log, SensorRenderer] = weakref.WeakKeyDictionary()
_registered: weakref.WeakValueDictionary[str, Log] = weakref.WeakValueDictionary()  # in-memory logs by name


def render_sensor_messages(
    log: Log, ticks: Sequence[int] | None = None, backend: str = "auto", progress: bool = False
) -> list:
    """Camera and LiDAR messages (`navsim_lite.io.writer.SensorMessage`) for ``write_log(..., sensors=)``.

    Default ticks: every frame tick (every 5th, the ticks that scene tokens' histories use); pass
    ``range(log.num_ticks)`` for all. Stores the calibration in ``log.metadata.extra["sensors"]``, so
    call it before writing the log.
    """
    from navsim_lite.io.channels import (
        CAMERA_CALIBRATION_TOPIC,
        CAMERA_TOPIC,
        LIDAR_TOPIC,
        SENSOR_TRANSFORMS_TOPIC,
    )
    from navsim_lite.io.writer import SensorMessage

    camera = attach_calibration(log).camera
    renderer = SensorRenderer(log, backend=backend)
    ticks = range(0, log.num_ticks, FRAME_STRIDE) if ticks is None else sorted(set(ticks))
    if progress:
        from rich.markup import escape
        from rich.progress import track

        ticks = track(ticks, description=escape(f"sensors {log.name}"), transient=True)
    messages = []  # time order, camera before LiDAR at each tick, as write_log merges them
    for tick in ticks:
        frame = renderer.render(tick)
        time_us = frame.timestamp_us
        stamp_us = (
            log.metadata.clock_origin_us + time_us
        )  # Foxglove's stamps are wall-clock, as the file's times
        messages.append(SensorMessage(CAMERA_TOPIC, time_us, camera_to_message(frame.camera.image, stamp_us)))
        messages.append(SensorMessage(LIDAR_TOPIC, time_us, lidar_to_message(frame.lidar, stamp_us)))
        # with every image, so that Foxglove can place it from any point of the log it starts playing at
        messages.append(
            SensorMessage(CAMERA_CALIBRATION_TOPIC, time_us, camera_calibration_message(camera, stamp_us))
        )
        messages.append(
            SensorMessage(SENSOR_TRANSFORMS_TOPIC, time_us, camera_transform_message(camera, stamp_us))
        )
    return messages


def write_log_with_sensors(log: Log, path):
    """`navsim_lite.io.write_log` with the camera and LiDAR of every frame tick rendered into the log's
    sensor channels (what ``--sensors`` on generation and import does)."""
    from navsim_lite.io import write_log

    return write_log(log, path, sensors=render_sensor_messages(log))


def load_sensors(
    source: AgentInput | SensorRefs,
    history: Sequence[int] | None = None,
    *,
    camera: bool | None = None,
    lidar: bool | None = None,
    log: Log | None = None,
    cache_dir: str | os.PathLike | None = None,
) -> list[SensorFrame]:
    """Sensor frames of the history ticks of ``source``, oldest first.

    ``history`` picks entries of ``source.ticks`` by position (NAVSIM's history indices: ``[-1]`` or
    ``[3]`` is the current frame); default all that the references declare (the runner gives an agent
    the frames, camera and LiDAR of its `SensorConfig`; asking for more is an error), and ``camera`` and
    ``lidar`` default to what they declare. ``log`` is the in-memory log for inputs without a
    ``log_path`` (or `register_log` it once). ``cache_dir`` (default ``$NAVSIM_LITE_SENSOR_CACHE``,
    none if unset) keeps rendered frames on disk. Frames read from a file carry the camera image only
    (no depth or labels). Each frame shows the world at its own tick only: no later tick is consulted.
    """
    refs = source.sensors if isinstance(source, AgentInput) else source
    if not isinstance(refs, SensorRefs):
        raise InputError(
            f"load_sensors needs an AgentInput with sensor references or SensorRefs, got {type(source).__name__}"
        )
    if not (refs.camera or refs.lidar) or refs.frames == ():
        raise InputError(f"load_sensors: {refs.log_name}: the agent's `sensors` (SensorConfig) asks for none")
    camera = refs.camera if camera is None else camera
    lidar = refs.lidar if lidar is None else lidar
    for name, wanted, declared in (("camera", camera, refs.camera), ("lidar", lidar, refs.lidar)):
        if wanted and not declared:
            raise InputError(
                f"load_sensors: {refs.log_name}: no {name} in this agent input: the agent's `sensors` "
                f"(SensorConfig) does not ask for it"
            )
    ticks = _select_ticks(refs, history)
    if log is None and refs.log_path is None:
        log = _registered.get(refs.log_name)
    if log is None:
        if refs.log_path is None:
            raise InputError(
                f"log {refs.log_name!r}: the agent input has no log_path and the log is not registered; "
                "pass log= to load_sensors or call navsim_lite.sensors.register_log(log)"
            )
        log = read_log_cached(refs.log_path)
    if log.name != refs.log_name:
        raise InputError(f"sensor refs are for log {refs.log_name!r}, but the log given is {log.name!r}")
    cache = (
        Path(cache_dir)
        if cache_dir is not None
        else (Path(os.environ[CACHE_ENV]) if os.environ.get(CACHE_ENV) else None)
    )
    stored = _stored_frames(refs.log_path, log, ticks, camera, lidar) if refs.log_path else {}
    frames = []
    for tick in ticks:
        frame = stored.get(tick)
        if frame is None:
            frame = _rendered(log, tick, camera, lidar, cache)
        frames.append(frame)
    return frames


def _select_ticks(refs: SensorRefs, history: Sequence[int] | None) -> list[int]:
    declared = range(len(refs.ticks)) if refs.frames is None else refs.frames
    if history is None:
        return [refs.ticks[i] for i in declared]
    ticks = []
    for index in history:
        if not -len(refs.ticks) <= int(index) < len(refs.ticks):
            raise InputError(
                f"history index {index} is out of range: the agent input has {len(refs.ticks)} history frames "
                f"(indices 0..{len(refs.ticks) - 1}, or negative from the current frame); future frames are never loaded"
            )
        position = int(index) % len(refs.ticks)
        if position not in declared:
            raise InputError(
                f"history index {index}: the agent's `sensors` (SensorConfig.history_frames) declares frames "
                f"{', '.join(map(str, declared))} only"
            )
        ticks.append(refs.ticks[position])
    return ticks


def read_log_cached(path: str) -> Log:
    """The decoded log at ``path``; the last few stay open so that consecutive tokens share one."""
    from navsim_lite.io.reader import read_log

    stat = os.stat(path)
    key = (os.path.abspath(path), stat.st_mtime_ns, stat.st_size)
    log = _open_logs.get(key)
    if log is None:
        log = _open_logs[key] = read_log(path)
        while len(_open_logs) > _MAX_OPEN_LOGS:
            _open_logs.popitem(last=False)
    _open_logs.move_to_end(key)
    return log


def register_log(log: Log) -> None:
    """Let `load_sensors` find an in-memory log (no file) by its name while the log lives."""
    _registered[log.name] = log


def renderer_for(log: Log) -> SensorRenderer:
    """The renderer of ``log``, kept as long as the log lives (its static world is built once)."""
    renderer = _renderers.get(log)
    if renderer is None:
        renderer = _renderers[log] = SensorRenderer(log)
    return renderer


def _stored_frames(
    path: str, log: Log, ticks: list[int], camera: bool, lidar: bool
) -> dict[int, SensorFrame]:
    """Frames whose requested sensors are all stored in the file."""
    from navsim_lite.io.channels import CAMERA_TOPIC, LIDAR_TOPIC
    from navsim_lite.io.reader import read_sensor_messages

    times = {int(log.timestamps_us[t]): t for t in ticks}
    start, end = min(times), max(times)
    images = (
        {us: m for us, m in read_sensor_messages(path, CAMERA_TOPIC, start, end) if us in times}
        if camera
        else {}
    )
    sweeps = (
        {us: m for us, m in read_sensor_messages(path, LIDAR_TOPIC, start, end) if us in times}
        if lidar
        else {}
    )
    frames = {}
    for us, tick in times.items():
        if (camera and us not in images) or (lidar and us not in sweeps):
            continue
        image = message_to_camera(images[us]) if camera else None
        frames[tick] = SensorFrame(
            tick=tick,
            timestamp_us=us,
            camera=CameraFrame(image, None, None) if camera else None,
            lidar=message_to_lidar(sweeps[us]) if lidar else None,
        )
    return frames


def _rendered(log: Log, tick: int, camera: bool, lidar: bool, cache: Path | None) -> SensorFrame:
    renderer = renderer_for(log)
    cache_file = None
    if cache is not None:
        cache_file = cache / _safe_name(log.name) / f"{tick:06d}-{_tick_fingerprint(renderer, tick)}.npz"
        frame = _read_cached(cache_file, tick, int(log.timestamps_us[tick]), camera, lidar)
        if frame is not None:
            return frame
    # Render both sensors so that a cached file always holds both.
    frame = renderer.render(tick, camera=True, lidar=True)
    if cache_file is not None:
        _write_cached(cache_file, frame)
    return SensorFrame(
        frame.tick, frame.timestamp_us, frame.camera if camera else None, frame.lidar if lidar else None
    )


def _safe_name(name: str) -> str:
    return "".join(c if c.isalnum() or c in "-_." else "_" for c in name)


def _tick_fingerprint(renderer: SensorRenderer, tick: int) -> str:
    """Hash of everything the tick's frame depends on: renderer version, rig, seed, map, ego pose, tracks."""
    log = renderer.log
    digest = hashlib.sha256()
    digest.update(
        json.dumps([RENDER_VERSION, renderer.rig.to_metadata(), renderer.seed], sort_keys=True).encode()
    )
    digest.update(_map_fingerprint(renderer).encode())
    digest.update(log.ego.poses[tick].tobytes())
    tracks = log.tracks
    valid = tracks.valid[tick]
    digest.update(tracks.tokens[valid].astype("U").tobytes())
    digest.update(tracks.types[valid].tobytes())
    for column in (tracks.x, tracks.y, tracks.heading, tracks.length, tracks.width, tracks.height):
        digest.update(np.ascontiguousarray(column[tick, valid]).tobytes())
    return digest.hexdigest()[:16]


def _map_fingerprint(renderer: SensorRenderer) -> str:
    cached = getattr(renderer, "_map_fingerprint", None)
    if cached is None:
        mesh = renderer.static_world.mesh
        digest = hashlib.sha256()
        for array in (mesh.vertices, mesh.faces, mesh.surface, mesh.colour):
            digest.update(np.ascontiguousarray(array).tobytes())
        cached = digest.hexdigest()
        renderer._map_fingerprint = cached
    return cached


def _read_cached(path: Path, tick: int, time_us: int, camera: bool, lidar: bool) -> SensorFrame | None:
    if not path.is_file():
        return None
    with np.load(path, allow_pickle=False) as data:
        camera_frame = CameraFrame(data["image"], data["depth"], data["labels"]) if camera else None
        points = LidarPoints(data["xyz"], data["intensity"], data["ring"]) if lidar else None
    return SensorFrame(tick, time_us, camera_frame, points)


def _write_cached(path: Path, frame: SensorFrame) -> None:
    from navsim_lite.io.atomic import atomic_write

    with atomic_write(path) as stream:
        np.savez_compressed(
            stream,
            image=frame.camera.image,
            depth=frame.camera.depth,
            labels=frame.camera.labels,
            xyz=frame.lidar.xyz,
            intensity=frame.lidar.intensity,
            ring=frame.lidar.ring,
        )


__all__ = ["load_sensors", "read_log_cached", "register_log", "render_sensor_messages", "renderer_for"]
