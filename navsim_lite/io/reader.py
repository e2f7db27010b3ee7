"""Reading scene logs: a whole `Log`, or one token's `Scene` / `AgentInput` through the chunk index.

A `LogFile` reads the summary, metadata, header and map once and then decodes only the chunks that
overlap the requested ticks. Every problem with the file raises `SceneLogError` naming the file, the
channel or field, and what is wrong; value checks (finite numbers, sorted timestamps, map references)
are `Log.validate`'s, run on what was read.
"""

from __future__ import annotations

import contextlib
import functools
import hashlib
import json
import math
import os
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from google.protobuf.message import DecodeError
from mcap.reader import SeekingReader

from navsim_lite.errors import SceneLogError
from navsim_lite.io import codec
from navsim_lite.io.channels import (
    DATA_CHANNELS,
    EGO_TOPIC,
    FORMAT_VERSION,
    HEADER_TOPIC,
    MAP_TOPIC,
    MESSAGE_ENCODING,
    METADATA_NAME,
    READABLE_MAJOR_VERSIONS,
    SENSOR_CHANNELS,
    TICK_TOPICS,
    TRACKS_TOPIC,
    TRAFFIC_LIGHTS_TOPIC,
    schema_name,
)
from navsim_lite.io.schemas import navsim_lite_scene_log_pb2 as pb
from navsim_lite.scene.ego import EgoStates, TrafficLights, TrafficLightStatus
from navsim_lite.scene.log import (
    FRAME_STRIDE,
    FUTURE_TICKS,
    HISTORY_TICKS,
    Log,
    LogMetadata,
    make_token,
    parse_token,
)
from navsim_lite.scene.map import Map
from navsim_lite.scene.scene import AgentInput, Scene
from navsim_lite.scene.tracks import Tracks


@functools.lru_cache(maxsize=32)
def _described_messages(descriptor: bytes) -> frozenset[str]:
    """Full names of the messages a protobuf schema's FileDescriptorSet describes (none if it is not one)."""
    from google.protobuf import descriptor_pb2

    try:
        files = descriptor_pb2.FileDescriptorSet.FromString(descriptor).file
    except DecodeError:
        return frozenset()
    return frozenset(
        f"{file.package}.{message.name}" if file.package else message.name
        for file in files
        for message in file.message_type
    )


METADATA_KEYS = (
    "format_version",
    "log_name",
    "source",
    "generator",
    "generator_version",
    "seed",
    "licence",
    "extra",
)
CLOCK_ORIGIN_KEY = "clock_origin_us"  # since format 2.0; 1.x files' times are their timestamps (origin 0)
# How a log is stored, not what it says: left out of `LogFile.content_digest`
NOT_CONTENT_KEYS = frozenset({"format_version", CLOCK_ORIGIN_KEY})
INT8_RANGE = (-128, 127)


@dataclass
class LogFileMetadata(LogMetadata):
    """`LogMetadata` plus what the file says about itself."""

    log_name: str = ""
    format_version: str = ""

    def log_metadata(self) -> LogMetadata:
        return LogMetadata(
            source=self.source,
            generator=self.generator,
            generator_version=self.generator_version,
            seed=self.seed,
            licence=self.licence,
            extra=self.extra,
            clock_origin_us=self.clock_origin_us,
        )


class LogFile:
    """An open .mcap scene log. Use as a context manager, or `close()` it."""

    def __init__(self, path: str | os.PathLike):
        self.path = Path(path)
        self.source = str(self.path)
        if not self.path.is_file():
            raise SceneLogError(
                self.source, "file", "does not exist" if not self.path.exists() else "is not a file"
            )
        self._stream = open(self.path, "rb")  # noqa: SIM115 (closed by close())
        try:
            with self._mcap_errors("file"):
                self._reader = SeekingReader(self._stream, validate_crcs=True)
                summary = self._reader.get_summary()
            if summary is None:
                raise SceneLogError(self.source, "file", "has no summary section (the writer did not finish)")
            self._summary = summary
            self._channels = {channel.topic: channel for channel in summary.channels.values()}
            for topic, message_class in DATA_CHANNELS.items():
                self._check_channel(topic, message_class)
        except BaseException:
            self._stream.close()
            raise
        self._metadata: LogFileMetadata | None = None
        self._header: pb.LogHeader | None = None
        self._map: Map | None = None
        self._static_checked = False
        self._static_payloads: dict[str, bytes] | None = None

    def close(self) -> None:
        self._stream.close()

    def __enter__(self) -> LogFile:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    # ------------------------------------------------------------ low level

    @contextlib.contextmanager
    def _mcap_errors(self, where: str) -> Iterator[None]:
        """Anything the MCAP library raises means a truncated or corrupt file."""
        try:
            yield
        except SceneLogError:
            raise
        except Exception as error:
            raise SceneLogError(
                self.source, where, f"truncated or corrupt MCAP ({type(error).__name__}: {error})"
            ) from None

    def _check_channel(self, topic: str, message_class) -> None:
        channel = self._channels.get(topic)
        if channel is None:
            raise SceneLogError(self.source, f"channel {topic}", "missing")
        if channel.message_encoding != MESSAGE_ENCODING:
            raise SceneLogError(
                self.source,
                f"channel {topic}",
                f"message encoding {channel.message_encoding!r}, expected {MESSAGE_ENCODING!r}",
            )
        schema = self._summary.schemas.get(channel.schema_id)
        expected = schema_name(message_class)
        found = schema.name if schema is not None else "none"
        if found != expected:
            raise SceneLogError(self.source, f"channel {topic}", f"schema {found!r}, expected {expected!r}")
        if schema.encoding != MESSAGE_ENCODING:
            raise SceneLogError(
                self.source,
                f"channel {topic}",
                f"schema encoding {schema.encoding!r}, expected {MESSAGE_ENCODING!r}",
            )
        if expected not in _described_messages(schema.data):
            raise SceneLogError(
                self.source,
                f"channel {topic}",
                f"schema {found!r}: its descriptor does not describe {expected}",
            )

    def _messages(self, topics, start_us: int | None = None, end_us: int | None = None):
        """(topic, log_time_ns, data) of ``topics`` with ``start_us <= time <= end_us``, in file order
        (callers order by the tick inside each message, which is cheaper than MCAP's log-time merge).
        Times here are the log's (its timestamps), the file's less the clock origin."""
        clock_ns = self.metadata.clock_origin_us * 1000
        start_ns = None if start_us is None else int(start_us) * 1000 + clock_ns
        end_ns = None if end_us is None else int(end_us) * 1000 + clock_ns
        with self._mcap_errors(f"channels {', '.join(topics)}"):
            for _, channel, message in self._reader.iter_messages(
                topics=topics, starting_at=start_ns, ending_at=end_ns, log_time_order=False
            ):
                yield channel.topic, message.log_time - clock_ns, message.data

    def _decode(self, topic: str, message_class, data: bytes, where: str):
        try:
            return message_class.FromString(data)
        except DecodeError as error:
            raise SceneLogError(
                self.source,
                f"channel {topic} {where}",
                f"cannot decode {schema_name(message_class)}: {error}",
            ) from None

    def _once_per_log(self, topic: str):
        """The decoded message of a once-per-log channel; header and map are read in one pass (usually one chunk)."""
        if self._static_payloads is None:
            found: dict[str, list[bytes]] = {HEADER_TOPIC: [], MAP_TOPIC: []}
            for found_topic, _, data in self._messages(list(found)):
                found[found_topic].append(data)
            for found_topic, payloads in found.items():
                if len(payloads) != 1:
                    raise SceneLogError(
                        self.source, f"channel {found_topic}", f"has {len(payloads)} messages, expected 1"
                    )
            self._static_payloads = {found_topic: payloads[0] for found_topic, payloads in found.items()}
        return self._decode(topic, DATA_CHANNELS[topic], self._static_payloads[topic], "message")

    # ------------------------------------------------------------ once per file

    @property
    def metadata(self) -> LogFileMetadata:
        if self._metadata is None:
            self._metadata = self._read_metadata()
        return self._metadata

    def content_digest(self) -> str:
        """BLAKE2b (32 hex digits) of what the log says: its metadata record and every scene message
        (topic, log time, payload) in file order. Not the file's bytes, so that the compressor's build, the
        chunking, the MCAP library's version and rendered sensor channels leave it unchanged; nor the format
        version and the clock origin (`NOT_CONTENT_KEYS`), which say how the scene is stored and where in
        calendar time it is placed, not what happens in it."""
        digest = hashlib.blake2b(digest_size=16)
        with self._mcap_errors("metadata"):
            records = [
                {key: value for key, value in r.metadata.items() if key not in NOT_CONTENT_KEYS}
                for r in self._reader.iter_metadata()
                if r.name == METADATA_NAME
            ]
        digest.update(json.dumps(records, sort_keys=True).encode())
        for topic, time_ns, data in self._messages(list(DATA_CHANNELS)):
            digest.update(f"\n{topic} {time_ns} {len(data)}\n".encode())
            digest.update(data)
        return digest.hexdigest()

    def _read_metadata(self) -> LogFileMetadata:
        with self._mcap_errors("metadata"):
            records = [r for r in self._reader.iter_metadata() if r.name == METADATA_NAME]
        if len(records) != 1:
            raise SceneLogError(
                self.source, f"metadata {METADATA_NAME!r}", f"found {len(records)} records, expected 1"
            )
        values = records[0].metadata
        for key in METADATA_KEYS:
            if key not in values:
                raise SceneLogError(self.source, f"metadata {key}", "missing")
        version = values["format_version"]
        if version.split(".")[0] not in READABLE_MAJOR_VERSIONS:
            raise SceneLogError(
                self.source,
                "metadata format_version",
                f"{version!r} is not supported (this reader reads {FORMAT_VERSION})",
            )
        try:
            seed = int(values["seed"]) if values["seed"] else None
        except ValueError:
            raise SceneLogError(
                self.source, "metadata seed", f"{values['seed']!r} is not an integer"
            ) from None
        try:
            extra = json.loads(values["extra"])
        except json.JSONDecodeError as error:
            raise SceneLogError(self.source, "metadata extra", f"not JSON: {error}") from None
        if not isinstance(extra, dict):
            raise SceneLogError(self.source, "metadata extra", "is not a JSON object")
        clock_origin = values.get(CLOCK_ORIGIN_KEY, "0")
        if not (clock_origin.isascii() and clock_origin.isdigit()):  # isdigit alone passes "²"
            raise SceneLogError(
                self.source, f"metadata {CLOCK_ORIGIN_KEY}", f"{clock_origin!r} is not a non-negative integer"
            )
        return LogFileMetadata(
            source=values["source"],
            generator=values["generator"],
            generator_version=values["generator_version"],
            seed=seed,
            licence=values["licence"],
            extra=extra,
            clock_origin_us=int(clock_origin),
            log_name=values["log_name"],
            format_version=version,
        )

    @property
    def header(self) -> pb.LogHeader:
        if self._header is None:
            header = self._once_per_log(HEADER_TOPIC)
            where = f"channel {HEADER_TOPIC} field"
            if not header.timestamps_us:
                raise SceneLogError(self.source, f"{where} timestamps_us", "the log has no ticks")
            if len(header.track_types) != len(header.track_tokens):
                raise SceneLogError(
                    self.source,
                    f"{where} track_types",
                    f"has {len(header.track_types)} entries for {len(header.track_tokens)} track tokens",
                )
            self._check_int8(f"{where} track_types", np.asarray(header.track_types, dtype=np.int64))
            self._check_vehicle(header, f"{where} vehicle")
            if header.log_name != self.metadata.log_name:
                raise SceneLogError(
                    self.source,
                    f"{where} log_name",
                    f"{header.log_name!r} differs from the metadata's {self.metadata.log_name!r}",
                )
            self._header = header
        return self._header

    def _check_vehicle(self, header: pb.LogHeader, where: str) -> None:
        """The ego's geometry enters every score: it must be there, finite and of positive size."""
        if not header.HasField("vehicle"):
            raise SceneLogError(self.source, where, "missing")
        for name in codec.VEHICLE_FIELDS:
            value = getattr(header.vehicle, name)
            if not (math.isfinite(value) and value > 0):
                raise SceneLogError(
                    self.source, f"{where}.{name}", f"is {value!r}, expected a finite length > 0 (metres)"
                )

    @property
    def log_name(self) -> str:
        return self.header.log_name

    @property
    def timestamps_us(self) -> np.ndarray:
        return np.asarray(self.header.timestamps_us, dtype=np.int64)

    @property
    def map(self) -> Map:
        if self._map is None:
            self._map = codec.map_from_proto(
                self._once_per_log(MAP_TOPIC), self.source, f"channel {MAP_TOPIC}"
            )
        return self._map

    def token_ticks(self) -> list[int]:
        return list(range(HISTORY_TICKS, len(self.header.timestamps_us) - FUTURE_TICKS, FRAME_STRIDE))

    def tokens(self) -> list[str]:
        return [make_token(self.log_name, tick) for tick in self.token_ticks()]

    # ------------------------------------------------------------ ticks

    def _check_int8(self, where: str, values: np.ndarray) -> None:
        """Enum columns are int8 in the scene model; refuse values that would wrap around."""
        bad = (values < INT8_RANGE[0]) | (values > INT8_RANGE[1])
        if bad.any():
            raise SceneLogError(self.source, where, f"value {int(values[bad][0])} is out of range")

    def _tick_messages(self, start: int, stop: int, topics) -> dict[str, list]:
        """Messages of ticks ``start .. stop-1`` per topic, in tick order; only chunks overlapping them are read."""
        window_us = self.timestamps_us[start:stop]
        rows: dict[str, list] = {topic: [None] * (stop - start) for topic in topics}
        # min/max rather than the ends: a window with unsorted timestamps still reads all of its ticks, and
        # Log.validate then names the problem.
        for topic, log_time_ns, data in self._messages(topics, int(window_us.min()), int(window_us.max())):
            message = self._decode(topic, DATA_CHANNELS[topic], data, f"at {log_time_ns} ns")
            if not start <= message.tick < stop:
                continue
            index = message.tick - start
            where = f"channel {topic} tick {message.tick}"
            if rows[topic][index] is not None:
                raise SceneLogError(self.source, where, "appears twice")
            if log_time_ns != int(window_us[index]) * 1000:
                raise SceneLogError(
                    self.source,
                    where,
                    f"log time {log_time_ns} ns differs from the header's {int(window_us[index])} us",
                )
            rows[topic][index] = message
        for topic, messages in rows.items():
            for index, message in enumerate(messages):
                if message is None:
                    raise SceneLogError(self.source, f"channel {topic} tick {start + index}", "missing")
        return rows

    def _window_log(self, start: int, stop: int, ego_only: bool = False) -> Log:
        """Ticks ``start .. stop-1`` as a validated `Log` with all tracks, or with the ego alone (no map,
        tracks or signals: what an `AgentInput` is made of)."""
        header = self.header
        rows = self._tick_messages(start, stop, (EGO_TOPIC,) if ego_only else TICK_TOPICS)
        ego_columns, commands = codec.ego_columns(rows[EGO_TOPIC])
        self._check_int8(f"channel {EGO_TOPIC} field driving_command", commands)
        if ego_only:
            tracks, lights = Tracks.empty(stop - start), TrafficLights.empty(stop - start)
        else:
            tracks, lights = (
                self._tracks(rows[TRACKS_TOPIC]),
                self._traffic_lights(rows[TRAFFIC_LIGHTS_TOPIC]),
            )
        # The map, route and signal references do not change between windows: check them with the first
        # window only (against an empty map afterwards), then attach the real map.
        check_static = not (ego_only or self._static_checked)
        log = Log(
            name=header.log_name,
            timestamps_us=self.timestamps_us[start:stop],
            map=self.map if check_static else Map(""),
            ego=EgoStates(**ego_columns),
            tracks=tracks,
            traffic_lights=lights,
            route_roadblock_ids=tuple(header.route_roadblock_ids) if check_static else (),
            driving_command=commands,
            metadata=self.metadata.log_metadata(),
            vehicle=codec.vehicle_from_proto(header.vehicle),
        )
        log.validate(self.source, first_tick=start)
        if not ego_only:
            self._static_checked = True
            log.map, log.route_roadblock_ids = self.map, tuple(header.route_roadblock_ids)
        return log

    def _tracks(self, messages: list[pb.TrackStates]) -> Tracks:
        header = self.header
        columns, valid = codec.track_columns(
            messages, len(header.track_tokens), self.source, f"channel {TRACKS_TOPIC}"
        )
        return Tracks(
            tokens=np.asarray(header.track_tokens, dtype=str),
            types=np.asarray(header.track_types, dtype=np.int8),
            valid=valid,
            **columns,
        )

    def _traffic_lights(self, messages: list[pb.TrafficLightStates]) -> TrafficLights:
        ids = self.header.traffic_light_ids
        where = f"channel {TRAFFIC_LIGHTS_TOPIC}"
        states = codec.traffic_light_rows(messages, len(ids), self.source, where)
        known = np.isin(states, [int(s) for s in TrafficLightStatus])
        if not known.all():
            raise SceneLogError(
                self.source,
                f"{where} field states",
                f"value {int(states[~known][0])} is not a TrafficLightStatus",
            )
        return TrafficLights(np.asarray(ids, dtype=str), states)

    # ------------------------------------------------------------ public

    def log(self) -> Log:
        return self._window_log(0, len(self.header.timestamps_us))

    def current_tick(self, token: str) -> int:
        try:
            log_name, tick = parse_token(token)
        except ValueError as error:
            raise SceneLogError(self.source, "token", str(error)) from None
        if log_name != self.log_name:
            raise SceneLogError(self.source, "token", f"{token!r} is not from log {self.log_name!r}")
        if tick not in self.token_ticks():
            ticks = self.token_ticks()
            span = (
                f"ticks {ticks[0]}..{ticks[-1]} every {FRAME_STRIDE}"
                if ticks
                else "none: the log is too short"
            )
            raise SceneLogError(
                self.source, "token", f"{token!r} is not a scene token of the log (tokens: {span})"
            )
        return tick

    def scene(self, token: str) -> Scene:
        """The token's `Scene`, decoding only its window (15 ticks of history, 50 of future) and the map."""
        return self._scene(token, ego_only=False)

    def agent_input(self, token: str) -> AgentInput:
        """The token's `AgentInput`, decoding only the ego history (16 ticks): no map, tracks or future."""
        return self._scene(token, ego_only=True).agent_input()

    def _scene(self, token: str, ego_only: bool) -> Scene:
        tick = self.current_tick(token)
        start = tick - HISTORY_TICKS
        window = self._window_log(start, tick + 1 if ego_only else tick + FUTURE_TICKS + 1, ego_only)
        seen = window.tracks.valid.any(axis=0)
        return Scene(
            token=token,
            log_name=window.name,
            current_tick=tick,
            window_start=start,
            timestamps_us=window.timestamps_us,
            map=window.map,
            ego=window.ego,
            tracks=window.tracks.select(None, np.flatnonzero(seen)),
            traffic_lights=window.traffic_lights,
            route_roadblock_ids=window.route_roadblock_ids,
            driving_command=window.driving_command,
            metadata=window.metadata,
            vehicle=window.vehicle,
            log_path=self.source,
        )

    def sensor_messages(self, topic: str, start_us: int, end_us: int) -> list[tuple[int, object]]:
        message_class = SENSOR_CHANNELS.get(topic)
        if message_class is None:
            raise SceneLogError(
                self.source, f"channel {topic}", f"not a sensor channel ({', '.join(SENSOR_CHANNELS)})"
            )
        self._check_channel(topic, message_class)
        found = sorted(
            (log_time_ns, data) for _, log_time_ns, data in self._messages([topic], start_us, end_us)
        )
        return [
            (log_time_ns // 1000, self._decode(topic, message_class, data, f"at {log_time_ns} ns"))
            for log_time_ns, data in found
        ]


def read_log(path: str | os.PathLike) -> Log:
    with LogFile(path) as log_file:
        return log_file.log()


def read_scene(path: str | os.PathLike, token: str) -> Scene:
    with LogFile(path) as log_file:
        return log_file.scene(token)


def read_agent_input(path: str | os.PathLike, token: str) -> AgentInput:
    with LogFile(path) as log_file:
        return log_file.agent_input(token)


def read_tokens(path: str | os.PathLike) -> list[str]:
    with LogFile(path) as log_file:
        return log_file.tokens()


def read_metadata(path: str | os.PathLike) -> LogFileMetadata:
    with LogFile(path) as log_file:
        return log_file.metadata


def read_sensor_messages(
    path: str | os.PathLike, topic: str, start_us: int, end_us: int
) -> list[tuple[int, object]]:
    """Sensor messages of ``topic`` with ``start_us <= timestamp_us <= end_us``, as (timestamp_us, message)."""
    with LogFile(path) as log_file:
        return log_file.sensor_messages(topic, start_us, end_us)
