"""Writing and reading scene logs: exact round trips, per-token reads, sensors, determinism, Foxglove view."""

from __future__ import annotations

import dataclasses
import os
import subprocess
import sys
from pathlib import Path

import mcap.reader
import numpy as np
import pytest
from foxglove_schemas_protobuf.CompressedImage_pb2 import CompressedImage
from foxglove_schemas_protobuf.PointCloud_pb2 import PointCloud
from mcap.reader import make_reader
from mcap_protobuf.decoder import DecoderFactory

from navsim_lite.errors import SceneLogError
from navsim_lite.io import (
    CAMERA_TOPIC,
    FORMAT_VERSION,
    LIDAR_TOPIC,
    SensorMessage,
    read_agent_input,
    read_log,
    read_metadata,
    read_scene,
    read_sensor_messages,
    read_tokens,
    write_log,
)
from navsim_lite.io.channels import (
    ALL_CHANNELS,
    BOXES_VIEW_TOPIC,
    EGO_POSE_TOPIC,
    EGO_TOPIC,
    HEADER_TOPIC,
    MAP_TOPIC,
    TICK_TOPICS,
    schema_name,
)
from navsim_lite.io.reader import LogFile
from navsim_lite.scene import AgentInput, EgoStatus, SensorRefs
from navsim_lite.scene.log import DEFAULT_CLOCK_ORIGIN_US
from tests.fixtures.roads import assert_same, junction_road_log
from tests.io.mcap_edit import rewrite


def _expected_scene(log, token, path):
    scene = log.scene(token)
    scene.log_path = str(path)
    return scene


def test_round_trip_is_exact(small_log, small_log_path):
    # the fixture exercises what a round trip could lose: holes, optional fields unset and set
    areas = small_log.map.areas.values()
    assert any(area.polygon.interiors for area in areas)
    assert {lane.speed_limit is None for lane in small_log.map.lanes.values()} == {True, False}
    assert not small_log.tracks.valid.all()
    assert_same(small_log, read_log(small_log_path), "log")


def test_round_trip_keeps_signed_zeros_and_extreme_values(tmp_path):
    log = junction_road_log()
    log.ego.ax[3] = -0.0
    log.ego.x[4] = 1e300
    log.ego.steering[5] = 5e-324  # the smallest subnormal double
    log.tracks.vx[10, 1] = -1234.5678901234567
    back = read_log(write_log(log, tmp_path / "extreme.mcap"))
    assert np.signbit(back.ego.ax[3]) and back.ego.ax[3] == 0.0
    assert back.ego.x[4] == 1e300 and back.ego.steering[5] == 5e-324
    assert_same(log, back, "log")


def test_round_trip_without_tracks_or_traffic_lights(tmp_path):
    log = junction_road_log(num_tracks=0, num_segments=1)
    assert log.tracks.num_objects == 0 and len(log.traffic_lights.ids) == 0
    path = write_log(log, tmp_path / "empty.mcap")
    assert_same(log, read_log(path), "log")
    token = log.tokens()[0]
    assert_same(_expected_scene(log, token, path), read_scene(path, token), token)


def test_read_scene_equals_log_scene_for_every_token(small_log, small_log_path):
    tokens = read_tokens(small_log_path)
    assert tokens == small_log.tokens() and len(tokens) == 7
    for token in tokens:
        scene = read_scene(small_log_path, token)
        assert scene.log_path == str(small_log_path)
        assert_same(_expected_scene(small_log, token, small_log_path), scene, token)


def test_read_scene_decodes_only_its_window(long_log, long_log_path, monkeypatch):
    decoded: dict[str, int] = {}
    chunks_read = []
    original_decode = LogFile._decode
    original_breakup = mcap.reader.breakup_chunk

    def counting_decode(self, topic, message_class, data, where):
        decoded[topic] = decoded.get(topic, 0) + 1
        return original_decode(self, topic, message_class, data, where)

    def counting_breakup(chunk, *args, **kwargs):
        chunks_read.append(chunk)
        return original_breakup(chunk, *args, **kwargs)

    monkeypatch.setattr(LogFile, "_decode", counting_decode)
    monkeypatch.setattr(mcap.reader, "breakup_chunk", counting_breakup)
    token = long_log.tokens()[-1]
    scene = read_scene(long_log_path, token)
    window = len(scene.timestamps_us)
    assert window == 66 < long_log.num_ticks / 2
    assert {topic: decoded[topic] for topic in TICK_TOPICS} == dict.fromkeys(TICK_TOPICS, window)
    # the chunks read are exactly those holding the header and map or overlapping the window, each once
    with open(long_log_path, "rb") as stream:
        summary = make_reader(stream).get_summary()
    static_ids = {c.id for c in summary.channels.values() if c.topic in (HEADER_TOPIC, MAP_TOPIC)}
    clock = read_metadata(long_log_path).clock_origin_us
    begin, end = ((clock + scene.timestamps_us[[0, -1]]) * 1000).tolist()
    expected = {
        (c.message_start_time, c.message_end_time)
        for c in summary.chunk_indexes
        if static_ids & set(c.message_index_offsets)
        or (c.message_end_time >= begin and c.message_start_time <= end)
    }
    read = [(c.message_start_time, c.message_end_time) for c in chunks_read]
    assert sorted(read) == sorted(expected)
    assert len(read) < len(summary.chunk_indexes) * 0.6

    decoded.clear()
    read_agent_input(long_log_path, token)
    assert decoded == {HEADER_TOPIC: 1, EGO_TOPIC: 16}  # no map, no tracks, no future


def test_agent_input_matches_and_holds_no_future(small_log, small_log_path, tmp_path):
    token = small_log.tokens()[2]
    agent_input = read_agent_input(small_log_path, token)
    assert_same(_expected_scene(small_log, token, small_log_path).agent_input(), agent_input, "agent_input")
    current_tick = int(token.rsplit(".", 1)[1])
    current_us = int(small_log.timestamps_us[current_tick])
    assert agent_input.timestamps_us.max() == current_us
    assert max(agent_input.sensors.ticks) == current_tick

    # nothing but history-sized values: no scene, log, map or track object is reachable
    def walk(value):
        if isinstance(value, (AgentInput, EgoStatus, SensorRefs)):
            for f in dataclasses.fields(value):
                walk(getattr(value, f.name))
        elif isinstance(value, tuple):
            for item in value:
                walk(item)
        else:
            assert isinstance(value, (np.ndarray, str, int, type(None))), (
                f"AgentInput reaches a {type(value)}"
            )
            if isinstance(value, np.ndarray):
                assert value.size <= 4

    walk(agent_input)
    # and changing the future in the file changes nothing the agent sees
    changed = junction_road_log()
    future = slice(current_tick + 1, None)
    changed.ego.x[future] += 50.0
    changed.ego.vx[future] = 0.0
    changed.driving_command[future] = 2
    changed.tracks.x[future] += 3.0
    changed_path = write_log(changed, tmp_path / small_log_path.name)
    assert_same(
        read_agent_input(small_log_path, token).ego_statuses,
        read_agent_input(changed_path, token).ego_statuses,
    )


def test_metadata_record(small_log, small_log_path):
    metadata = read_metadata(small_log_path)
    assert metadata.log_name == small_log.name and metadata.format_version == FORMAT_VERSION
    assert_same(small_log.metadata, metadata.log_metadata(), "metadata")
    assert metadata.extra == {"road": "straight", "segments": 2, "lanes_per_segment": 2}


def test_same_log_gives_byte_identical_files(tmp_path):
    first = write_log(junction_road_log(), tmp_path / "a" / "log.mcap")
    second = write_log(junction_road_log(), tmp_path / "b" / "other-name.mcap")
    assert first.read_bytes() == second.read_bytes()
    assert first.stat().st_mode & 0o777 == 0o644  # not the 0600 of the temporary file
    # and so does another process (hash seeds, import order and the like must not matter)
    code = (
        "import sys; from navsim_lite.io import write_log; from tests.fixtures.roads import junction_road_log; "
        "write_log(junction_road_log(), sys.argv[1])"
    )
    env = {**os.environ, "PYTHONHASHSEED": "12345", "PYTHONPATH": str(Path(__file__).resolve().parents[2])}
    subprocess.run([sys.executable, "-c", code, str(tmp_path / "process.mcap")], check=True, env=env)
    assert (tmp_path / "process.mcap").read_bytes() == first.read_bytes()
    other_seed = write_log(junction_road_log(seed=8), tmp_path / "c.mcap")
    assert other_seed.read_bytes() != first.read_bytes()


def test_channels_schemas_and_generic_decoding(small_log, small_log_path):
    """Every channel carries a self-describing protobuf schema that a generic reader (as Foxglove is)
    decodes without navsim_lite's code; the view channels agree with the data."""
    with open(small_log_path, "rb") as stream:
        reader = make_reader(stream, decoder_factories=[DecoderFactory()])
        summary = reader.get_summary()
        channels = {c.topic: summary.schemas[c.schema_id].name for c in summary.channels.values()}
        assert channels == {topic: schema_name(cls) for topic, cls in ALL_CHANNELS.items()}
        assert (
            channels[CAMERA_TOPIC] == "foxglove.CompressedImage"
            and channels[LIDAR_TOPIC] == "foxglove.PointCloud"
        )
        assert channels[EGO_POSE_TOPIC] == "foxglove.FrameTransform"
        poses, boxes = [], []
        for _, channel, message, decoded in reader.iter_decoded_messages():
            assert channel.message_encoding == "protobuf"
            if channel.topic == EGO_POSE_TOPIC:
                poses.append((message.log_time, decoded.translation.x, decoded.translation.y))
                assert (
                    decoded.timestamp.ToNanoseconds() == message.log_time
                )  # Foxglove's stamp, the same clock
            elif channel.topic == BOXES_VIEW_TOPIC:
                boxes.append(len(decoded.entities))
    # the file's clock: the log's timestamps from its origin (2026-01-01 where the source has no clock)
    assert small_log.metadata.clock_origin_us == DEFAULT_CLOCK_ORIGIN_US
    assert [p[0] for p in poses] == ((DEFAULT_CLOCK_ORIGIN_US + small_log.timestamps_us) * 1000).tolist()
    np.testing.assert_array_equal([p[1] for p in poses], small_log.ego.x)
    np.testing.assert_array_equal([p[2] for p in poses], small_log.ego.y)
    assert boxes == (small_log.tracks.valid.sum(axis=1) + 1).tolist()  # tracks plus the ego


def test_clock_origin_moves_the_file_in_time_but_not_the_scene(small_log, small_log_path, tmp_path):
    """Logs whose timestamps are Unix times already (origin 0, as OpenScene's) and files written before
    format 1.1 (no origin: read as 0) read back the same timestamps; the content digest, and so a split's
    fingerprint, does not depend on the origin."""
    unix_clock = dataclasses.replace(small_log.metadata, clock_origin_us=0)
    unix_path = write_log(dataclasses.replace(small_log, metadata=unix_clock), tmp_path / "unix.mcap")
    assert unix_path.read_bytes() != small_log_path.read_bytes()
    assert read_metadata(unix_path).clock_origin_us == 0
    np.testing.assert_array_equal(read_log(unix_path).timestamps_us, small_log.timestamps_us)
    with LogFile(unix_path) as unix_file, LogFile(small_log_path) as default_file:
        assert unix_file.content_digest() == default_file.content_digest()

    def drop_origin(values):
        return {key: value for key, value in values.items() if key != "clock_origin_us"}

    old_path = rewrite(unix_path, tmp_path / "format-1.0.mcap", edit_metadata=drop_origin)
    assert_same(read_log(unix_path), read_log(old_path), "log")
    bad_path = rewrite(
        small_log_path, tmp_path / "bad.mcap", edit_metadata=lambda v: {**v, "clock_origin_us": "-5"}
    )
    with pytest.raises(
        SceneLogError, match=r"bad.mcap: metadata clock_origin_us: '-5' is not a non-negative"
    ):
        read_log(bad_path)


def test_sensor_channels_round_trip(small_log, tmp_path):
    t = small_log.timestamps_us
    camera = [
        SensorMessage(
            CAMERA_TOPIC,
            int(t[i]),
            CompressedImage(frame_id="camera_front", data=bytes([i]) * 7, format="jpeg"),
        )
        for i in range(0, small_log.num_ticks, 5)
    ]
    lidar = [
        SensorMessage(
            LIDAR_TOPIC,
            int(t[i]) + 50,
            PointCloud(frame_id="lidar_top", point_stride=12, data=b"\x00" * 12 * i),
        )
        for i in range(0, small_log.num_ticks, 10)
    ]
    path = write_log(
        small_log, tmp_path / "sensors.mcap", sensors=sorted(camera + lidar, key=lambda s: s.timestamp_us)
    )
    assert_same(small_log, read_log(path), "log")
    got = read_sensor_messages(path, CAMERA_TOPIC, int(t[10]), int(t[30]))
    assert [time_us for time_us, _ in got] == [int(t[i]) for i in (10, 15, 20, 25, 30)]
    assert [m.data for _, m in got] == [bytes([i]) * 7 for i in (10, 15, 20, 25, 30)]
    got = read_sensor_messages(path, LIDAR_TOPIC, int(t[0]), int(t[-1]) + 100)
    assert [(time_us, m.data) for time_us, m in got] == [(s.timestamp_us, s.message.data) for s in lidar]
    with pytest.raises(SceneLogError, match="not a sensor channel"):
        read_sensor_messages(path, "/sensors/radar", 0, 1)


def test_bad_sensor_streams_are_refused(small_log, tmp_path):
    t = int(small_log.timestamps_us[0])
    path = tmp_path / "bad.mcap"
    with pytest.raises(SceneLogError, match=r"bad.mcap: sensor topic '/sensors/radar': not a sensor channel"):
        write_log(small_log, path, sensors=[SensorMessage("/sensors/radar", t, CompressedImage())])
    with pytest.raises(SceneLogError, match=r"channel /sensors/lidar_top: message is CompressedImage"):
        write_log(small_log, path, sensors=[SensorMessage(LIDAR_TOPIC, t, CompressedImage())])
    unsorted = [
        SensorMessage(CAMERA_TOPIC, t + 10, CompressedImage()),
        SensorMessage(CAMERA_TOPIC, t, CompressedImage()),
    ]
    with pytest.raises(SceneLogError, match=r"channel /sensors/camera_front: timestamp .* is not after"):
        write_log(small_log, path, sensors=unsorted)
    assert list(tmp_path.iterdir()) == []  # no partial or temporary file is left


def test_write_validates_first_and_is_atomic(small_log_path, tmp_path):
    target = tmp_path / "log.mcap"
    target.write_bytes(small_log_path.read_bytes())
    bad = junction_road_log()
    bad.ego.y[12] = np.nan
    with pytest.raises(SceneLogError, match=r"log.mcap: ego.y: contains nan"):
        write_log(bad, target)
    assert target.read_bytes() == small_log_path.read_bytes()  # the old file is untouched
    assert sorted(p.name for p in tmp_path.iterdir()) == ["log.mcap"]
    bad = junction_road_log()
    bad.timestamps_us = bad.timestamps_us - bad.timestamps_us[0] - 1
    bad.metadata.clock_origin_us = 0
    with pytest.raises(SceneLogError, match=r"timestamps_us: timestamp -1 \+ clock origin 0 is negative"):
        write_log(bad, target)
    bad = junction_road_log()
    bad.metadata.extra = {"gain": float("nan")}
    with pytest.raises(SceneLogError, match=r"metadata.extra: is not JSON-serialisable"):
        write_log(bad, target)


def test_io_does_not_import_torch():
    code = "import sys, navsim_lite.io; assert 'torch' not in sys.modules, 'navsim_lite.io imported torch'"
    subprocess.run([sys.executable, "-c", code], check=True)
