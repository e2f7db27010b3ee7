"""`write_log`: one `Log` -> one chunk-indexed, zstd-compressed, protobuf-encoded .mcap file.

Times: MCAP log times (and the stamps in Foxglove's messages) are the log's timestamps plus its
``clock_origin_us`` (the recording's own clock where its source has one, else a fixed date), so that a
player shows a date rather than 1970; the reader subtracts it again.

Layout: the metadata record, then at the first tick the header, the semantic map and its Foxglove view,
then per tick (in time order) the ego transform, ego state, track states, traffic-light states and track
boxes, with sensor messages merged in by time. Chunks are small so that a reader of one scene
decompresses little more than that scene's window.
"""

from __future__ import annotations

import heapq
import json
import os
from collections.abc import Iterable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from mcap.writer import CompressionType, Writer
from mcap_protobuf.schema import build_file_descriptor_set

from navsim_lite.errors import SceneLogError
from navsim_lite.io import codec, foxglove_view
from navsim_lite.io.atomic import atomic_write
from navsim_lite.io.channels import (
    ALL_CHANNELS,
    BOXES_VIEW_TOPIC,
    EGO_POSE_TOPIC,
    EGO_TOPIC,
    FORMAT_VERSION,
    HEADER_TOPIC,
    MAP_TOPIC,
    MAP_VIEW_TOPIC,
    MCAP_PROFILE,
    MESSAGE_ENCODING,
    METADATA_NAME,
    SENSOR_CHANNELS,
    TRACKS_TOPIC,
    TRAFFIC_LIGHTS_TOPIC,
    schema_name,
)
from navsim_lite.io.schemas import navsim_lite_scene_log_pb2 as pb
from navsim_lite.scene.ego import EGO_FIELDS
from navsim_lite.scene.log import Log, LogMetadata
from navsim_lite.scene.tracks import TRACK_FIELDS

CHUNK_SIZE = 128 * 1024  # bytes of uncompressed messages per chunk: ~7 ticks of a busy log


@dataclass
class SensorMessage:
    """A sensor frame for one of the reserved sensor channels (``CAMERA_TOPIC`` or ``LIDAR_TOPIC``)."""

    topic: str
    timestamp_us: int
    message: Any  # foxglove CompressedImage (camera) or PointCloud (lidar)


def metadata_record(log: Log, source: str) -> dict[str, str]:
    """The MCAP metadata record (string -> string): provenance, format version and log name."""
    meta: LogMetadata = log.metadata
    return {
        "format_version": FORMAT_VERSION,
        "log_name": log.name,
        "source": meta.source,
        "generator": meta.generator,
        "generator_version": meta.generator_version,
        "seed": "" if meta.seed is None else str(int(meta.seed)),
        "licence": meta.licence,
        "extra": _extra_json(meta.extra, source),
        "clock_origin_us": str(int(meta.clock_origin_us)),
    }


def _extra_json(extra: dict[str, Any], source: str) -> str:
    try:
        return json.dumps(extra, separators=(",", ":"), allow_nan=False)
    except (TypeError, ValueError) as error:
        raise SceneLogError(source, "metadata.extra", f"is not JSON-serialisable: {error}") from None


def header_message(log: Log) -> pb.LogHeader:
    return pb.LogHeader(
        log_name=log.name,
        timestamps_us=log.timestamps_us.tolist(),
        track_tokens=log.tracks.tokens.tolist(),
        track_types=log.tracks.types.tolist(),
        traffic_light_ids=log.traffic_lights.ids.tolist(),
        route_roadblock_ids=log.route_roadblock_ids,
        vehicle=codec.vehicle_to_proto(log.vehicle),
    )


def _tick_messages(log: Log) -> Iterator[tuple[int, str, Any]]:
    """(time_us, topic, message) of the log, in time order (log time; the views carry wall-clock stamps)."""
    clock = int(log.metadata.clock_origin_us)
    t0 = int(log.timestamps_us[0])
    yield t0, HEADER_TOPIC, header_message(log)
    yield t0, MAP_TOPIC, codec.map_to_proto(log.map)
    yield t0, MAP_VIEW_TOPIC, foxglove_view.map_scene(log.map, clock + t0)
    ego, tracks = log.ego, log.tracks
    for tick, time_us in enumerate(log.timestamps_us.tolist()):
        yield (
            time_us,
            EGO_POSE_TOPIC,
            foxglove_view.ego_transform(clock + time_us, ego.x[tick], ego.y[tick], ego.heading[tick]),
        )
        ego_values = {name: float(getattr(ego, name)[tick]) for name in EGO_FIELDS}
        yield time_us, EGO_TOPIC, codec.ego_to_proto(tick, ego_values, int(log.driving_command[tick]))
        columns = {name: getattr(tracks, name)[tick] for name in TRACK_FIELDS}
        yield time_us, TRACKS_TOPIC, codec.tracks_to_proto(tick, columns, tracks.valid[tick])
        yield (
            time_us,
            TRAFFIC_LIGHTS_TOPIC,
            pb.TrafficLightStates(tick=tick, states=log.traffic_lights.states[tick].tolist()),
        )
        yield (
            time_us,
            BOXES_VIEW_TOPIC,
            foxglove_view.boxes_scene(
                clock + time_us, tracks.tokens, tracks.types, columns, tracks.valid[tick], log.vehicle
            ),
        )


def _sensor_messages(sensors: Iterable[SensorMessage], source: str) -> Iterator[tuple[int, str, Any]]:
    """Check topic, type and time order of the sensor stream while passing it on."""
    last_us: dict[str, int] = {}
    for sensor in sensors:
        expected = SENSOR_CHANNELS.get(sensor.topic)
        if expected is None:
            raise SceneLogError(
                source,
                f"sensor topic {sensor.topic!r}",
                f"not a sensor channel ({', '.join(SENSOR_CHANNELS)})",
            )
        if not isinstance(sensor.message, expected):
            raise SceneLogError(
                source,
                f"channel {sensor.topic}",
                f"message is {type(sensor.message).__name__}, expected {schema_name(expected)}",
            )
        time_us = int(sensor.timestamp_us)
        if time_us < 0:
            raise SceneLogError(
                source, f"channel {sensor.topic}", f"negative timestamp {time_us} (MCAP times are unsigned)"
            )
        if time_us <= last_us.get(sensor.topic, -1):
            raise SceneLogError(
                source,
                f"channel {sensor.topic}",
                f"timestamp {time_us} is not after {last_us[sensor.topic]} (sort by time)",
            )
        last_us[sensor.topic] = time_us
        yield time_us, sensor.topic, sensor.message


def write_log(log: Log, path: str | os.PathLike, sensors: Iterable[SensorMessage] | None = None) -> Path:
    """Validate ``log`` and write it to ``path`` atomically (temp file + rename); returns the path.

    The same log (and sensors) always gives a byte-identical file.
    """
    path = Path(path)
    log.validate(str(path))
    first_time_us = int(log.timestamps_us[0]) + int(log.metadata.clock_origin_us)
    if first_time_us < 0:
        raise SceneLogError(
            str(path),
            "timestamps_us",
            f"timestamp {int(log.timestamps_us[0])} + clock origin {int(log.metadata.clock_origin_us)} is"
            " negative (MCAP times are unsigned)",
        )
    with atomic_write(path) as stream:
        _write(log, stream, sensors or (), str(path))
    return path


def _write(log: Log, stream, sensors: Iterable[SensorMessage], source: str) -> None:
    writer = Writer(stream, chunk_size=CHUNK_SIZE, compression=CompressionType.ZSTD)
    writer.start(profile=MCAP_PROFILE, library="navsim-lite")
    schema_ids: dict[str, int] = {}
    channel_ids = {}
    for topic, message_class in ALL_CHANNELS.items():
        name = schema_name(message_class)
        if name not in schema_ids:
            data = build_file_descriptor_set(message_class).SerializeToString()
            schema_ids[name] = writer.register_schema(name=name, encoding=MESSAGE_ENCODING, data=data)
        schema_id = schema_ids[name]
        channel_ids[topic] = writer.register_channel(
            topic=topic, message_encoding=MESSAGE_ENCODING, schema_id=schema_id
        )
    writer.add_metadata(METADATA_NAME, metadata_record(log, source))
    sequence: dict[str, int] = {}
    # Stable merge: log messages before sensor messages of the same time.
    merged = heapq.merge(_tick_messages(log), _sensor_messages(sensors, source), key=lambda item: item[0])
    clock = int(log.metadata.clock_origin_us)
    for time_us, topic, message in merged:
        time_ns = (clock + time_us) * 1000
        sequence[topic] = sequence.get(topic, -1) + 1
        writer.add_message(
            channel_id=channel_ids[topic],
            log_time=time_ns,
            publish_time=time_ns,
            sequence=sequence[topic],
            data=message.SerializeToString(deterministic=True),
        )
    writer.finish()
