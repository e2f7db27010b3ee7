"""Every way a scene log can be broken gives a `SceneLogError` naming the file, the channel or field, and
the problem, from read_log and from read_scene alike; the CLI prints it as one line and exits 1."""

from __future__ import annotations

import math
import re

import pytest
from foxglove_schemas_protobuf.PointCloud_pb2 import PointCloud
from mcap_protobuf.schema import build_file_descriptor_set

from navsim_lite.errors import SceneLogError
from navsim_lite.io import read_agent_input, read_log, read_metadata, read_scene, read_tokens
from navsim_lite.io.channels import EGO_TOPIC, HEADER_TOPIC, MAP_TOPIC, TRACKS_TOPIC, TRAFFIC_LIGHTS_TOPIC
from navsim_lite.io.schemas import navsim_lite_scene_log_pb2 as pb
from tests.io.mcap_edit import rewrite

TOKEN = "straight-000001.0030"  # its window holds ticks 15..80


def _edit_topic(topic: str, message_class, change, tick: int | None = None):
    """An `edit` that decodes the messages of ``topic`` (one ``tick`` only, if given) and applies ``change``."""

    def edit(found_topic, log_time, data):
        if found_topic != topic:
            return [(log_time, data)]
        message = message_class.FromString(data)
        if tick is not None and getattr(message, "tick", None) != tick:
            return [(log_time, data)]
        change(message)
        return [(log_time, message.SerializeToString())]

    return edit


def _retime(small_log_path, tmp_path, new_times_us: dict[int, int]):
    """Move ticks to new timestamps, consistently in the header and the tick messages."""
    header = pb.LogHeader.FromString(
        next(data for topic, _, data in _messages(small_log_path) if topic == HEADER_TOPIC)
    )
    old = list(header.timestamps_us)
    clock = read_metadata(small_log_path).clock_origin_us  # the file's times are the log's plus this
    by_old_ns = {(clock + old[tick]) * 1000: (clock + new) * 1000 for tick, new in new_times_us.items()}

    def edit(topic, log_time, data):
        if topic == HEADER_TOPIC:
            message = pb.LogHeader.FromString(data)
            for tick, new in new_times_us.items():
                message.timestamps_us[tick] = new
            return [(log_time, message.SerializeToString())]
        return [(by_old_ns.get(log_time, log_time), data)]

    return rewrite(small_log_path, tmp_path / "retimed.mcap", edit=edit)


def _messages(path):
    from mcap.reader import make_reader

    with open(path, "rb") as stream:
        return [
            (c.topic, m.log_time, m.data)
            for _, c, m in make_reader(stream).iter_messages(log_time_order=False)
        ]


def _assert_error(read, path, where: str, problem: str):
    with pytest.raises(SceneLogError) as caught:
        read()
    error = caught.value
    assert error.source == str(path)
    assert re.search(where, error.where), f"where={error.where!r}"
    assert re.search(problem, error.problem), f"problem={error.problem!r}"
    assert "\n" not in str(error)


def _both_reads(path, where, problem):
    _assert_error(lambda: read_log(path), path, where, problem)
    _assert_error(lambda: read_scene(path, TOKEN), path, where, problem)


def test_missing_file(tmp_path):
    path = tmp_path / "nope.mcap"
    for read in (read_log, read_tokens, read_metadata, lambda p: read_scene(p, TOKEN)):
        _assert_error(lambda read=read: read(path), path, "file", "does not exist")
    _assert_error(lambda: read_log(tmp_path), tmp_path, "file", "is not a file")


@pytest.mark.parametrize("keep", [0.5, 0.98, 40, 3])
def test_truncated_file(small_log_path, tmp_path, keep):
    data = small_log_path.read_bytes()
    path = tmp_path / "truncated.mcap"
    path.write_bytes(data[: int(len(data) * keep) if keep < 1 else keep])
    _both_reads(path, "file", "truncated or corrupt MCAP")


@pytest.mark.parametrize("chunk", [0, -1])
def test_corrupted_chunk(small_log_path, tmp_path, chunk):
    """A flipped byte inside a chunk the reader needs fails its CRC."""
    from mcap.reader import make_reader

    with open(small_log_path, "rb") as stream:
        summary = make_reader(stream).get_summary()
    tracks_id = next(c.id for c in summary.channels.values() if c.topic == TRACKS_TOPIC)
    chunks = [c for c in summary.chunk_indexes if tracks_id in c.message_index_offsets]
    target = chunks[chunk]
    data = bytearray(small_log_path.read_bytes())
    data[target.chunk_start_offset + target.chunk_length - 10] ^= 0x5A  # inside the compressed records
    path = tmp_path / "flipped.mcap"
    path.write_bytes(bytes(data))
    _assert_error(lambda: read_log(path), path, "^channels ", "truncated or corrupt MCAP")


def test_not_an_mcap_file(tmp_path):
    path = tmp_path / "notes.mcap"
    path.write_text("these are not the logs you are looking for\n" * 10)
    _both_reads(path, "file", "truncated or corrupt MCAP")


def test_wrong_schema(small_log_path, tmp_path):
    schema = ("foxglove.PointCloud", build_file_descriptor_set(PointCloud).SerializeToString())
    path = rewrite(small_log_path, tmp_path / "schema.mcap", schema_of={TRACKS_TOPIC: schema})
    _both_reads(
        path, "channel /tracks/state", "schema 'foxglove.PointCloud', expected 'navsim_lite.TrackStates'"
    )


@pytest.mark.parametrize("topic", [HEADER_TOPIC, MAP_TOPIC, EGO_TOPIC, TRACKS_TOPIC, TRAFFIC_LIGHTS_TOPIC])
def test_missing_channel(small_log_path, tmp_path, topic):
    path = rewrite(small_log_path, tmp_path / "missing.mcap", drop_channels=(topic,))
    _both_reads(path, f"channel {topic}$", "missing")


def test_missing_and_duplicate_tick_messages(small_log_path, tmp_path):
    def drop_tick_40(topic, log_time, data):
        if topic == TRACKS_TOPIC and pb.TrackStates.FromString(data).tick == 40:
            return []
        return [(log_time, data)]

    path = rewrite(small_log_path, tmp_path / "gap.mcap", edit=drop_tick_40)
    _both_reads(path, "channel /tracks/state tick 40", "missing")

    def twice(topic, log_time, data):
        repeat = topic == EGO_TOPIC and pb.EgoState.FromString(data).tick == 41
        return [(log_time, data)] * (2 if repeat else 1)

    path = rewrite(small_log_path, tmp_path / "twice.mcap", edit=twice)
    _both_reads(path, "channel /ego/state tick 41", "appears twice")


def test_message_time_disagrees_with_header(small_log_path, tmp_path):
    def late(topic, log_time, data):
        tick = pb.TrafficLightStates.FromString(data).tick if topic == TRAFFIC_LIGHTS_TOPIC else None
        return [(log_time + 7_000 if tick == 50 else log_time, data)]

    path = rewrite(small_log_path, tmp_path / "late.mcap", edit=late)
    _both_reads(
        path, "channel /traffic_lights/state tick 50", r"log time \d+ ns differs from the header's \d+ us"
    )


def test_undecodable_message(small_log_path, tmp_path):
    def garbage(topic, log_time, data):
        return [(log_time, b"\xff\xff\xff" if topic == EGO_TOPIC else data)]

    path = rewrite(small_log_path, tmp_path / "garbage.mcap", edit=garbage)
    _both_reads(path, "channel /ego/state at \\d+ ns", "cannot decode navsim_lite.EgoState")


def test_unsorted_timestamps(small_log, small_log_path, tmp_path):
    t = small_log.timestamps_us
    path = _retime(small_log_path, tmp_path, {40: int(t[41]) + 1})  # tick 40 now after tick 41
    _both_reads(path, "^timestamps_us$", r"timestamps not sorted: \d+ at tick 41$")


def test_duplicate_timestamps(small_log, small_log_path, tmp_path):
    path = _retime(small_log_path, tmp_path, {41: int(small_log.timestamps_us[40])})
    _both_reads(path, "^timestamps_us$", r"duplicate timestamp \d+ at tick 41$")


@pytest.mark.parametrize("value", [math.nan, math.inf, -math.inf])
def test_non_finite_track_and_ego_values(small_log_path, tmp_path, value):
    def set_x(message):
        message.x[1] = value

    edit = _edit_topic(TRACKS_TOPIC, pb.TrackStates, set_x, tick=45)
    path = rewrite(small_log_path, tmp_path / "track.mcap", edit=edit)
    # the tick in the file, also where a token's window starts later (ticks 15..80 for TOKEN)
    _both_reads(path, "^tracks.x$", r"contains -?(nan|inf) \(NaN or inf\) at tick 45 of track '[^']+'$")

    def set_yaw_rate(message):
        message.yaw_rate = value

    edit = _edit_topic(EGO_TOPIC, pb.EgoState, set_yaw_rate, tick=33)
    path = rewrite(small_log_path, tmp_path / "ego.mcap", edit=edit)
    _both_reads(path, "^ego.yaw_rate$", r"contains -?(nan|inf) \(NaN or inf\) at tick 33$")


def test_agent_input_checks_the_history_it_reads(small_log_path, tmp_path):
    def set_x(message):
        message.x = math.nan

    path = rewrite(
        small_log_path, tmp_path / "ego.mcap", edit=_edit_topic(EGO_TOPIC, pb.EgoState, set_x, tick=20)
    )
    _assert_error(lambda: read_agent_input(path, TOKEN), path, "^ego.x$", "contains nan .* at tick 20$")
    path = rewrite(
        small_log_path, tmp_path / "gap.mcap", edit=lambda t, time, d: [] if t == EGO_TOPIC else [(time, d)]
    )
    _assert_error(lambda: read_agent_input(path, TOKEN), path, "channel /ego/state tick 15", "missing")
    _assert_error(
        lambda: read_agent_input(path, "straight-000001.0011"), path, "^token$", "not a scene token"
    )


def test_non_finite_map_geometry(small_log_path, tmp_path):
    def poison(message):
        message.areas[0].polygon.interiors[0].xy[3] = math.nan

    path = rewrite(small_log_path, tmp_path / "map.mcap", edit=_edit_topic(MAP_TOPIC, pb.SemanticMap, poison))
    _both_reads(path, r"area 'junction0'.polygon.interiors\[0\]", "contains NaN or inf")


def test_map_id_referenced_but_not_defined(small_log_path, tmp_path):
    def drop_lane(message):
        keep = [lane for lane in message.lanes if lane.id != "s1-lane0"]
        del message.lanes[:]
        message.lanes.extend(keep)

    path = rewrite(
        small_log_path, tmp_path / "lane.mcap", edit=_edit_topic(MAP_TOPIC, pb.SemanticMap, drop_lane)
    )
    _both_reads(path, r"lane 'j0-conn0'.successors", "lane 's1-lane0' is not defined")

    def bad_route(message):
        message.route_roadblock_ids.append("rb-nowhere")

    path = rewrite(
        small_log_path, tmp_path / "route.mcap", edit=_edit_topic(HEADER_TOPIC, pb.LogHeader, bad_route)
    )
    _both_reads(path, "route_roadblock_ids", "roadblock 'rb-nowhere' is not defined")


def test_map_element_defined_twice_or_with_unknown_layer(small_log_path, tmp_path):
    def duplicate(message):
        message.roadblocks.append(message.roadblocks[0])

    path = rewrite(
        small_log_path, tmp_path / "twice.mcap", edit=_edit_topic(MAP_TOPIC, pb.SemanticMap, duplicate)
    )
    _both_reads(path, "channel /map roadblock 'rb0'", "id defined twice")

    def unknown_layer(message):
        message.areas[1].layer = 42

    path = rewrite(
        small_log_path, tmp_path / "layer.mcap", edit=_edit_topic(MAP_TOPIC, pb.SemanticMap, unknown_layer)
    )
    _both_reads(path, "channel /map area 'stop0'.layer", "42 is not a MapLayer")


def test_track_arrays_of_the_wrong_length_and_bad_enums(small_log_path, tmp_path):
    def short(message):
        del message.heading[-1]

    path = rewrite(
        small_log_path, tmp_path / "short.mcap", edit=_edit_topic(TRACKS_TOPIC, pb.TrackStates, short, 20)
    )
    _both_reads(path, "channel /tracks/state tick 20 field heading", "has 4 values for 5 tracks")

    def wrap(message):
        message.driving_command = 257  # would wrap to 1 as int8

    path = rewrite(small_log_path, tmp_path / "wrap.mcap", edit=_edit_topic(EGO_TOPIC, pb.EgoState, wrap, 30))
    _both_reads(path, "channel /ego/state field driving_command", "value 257 is out of range")

    def unknown_light(message):
        message.states[0] = 9

    path = rewrite(
        small_log_path,
        tmp_path / "light.mcap",
        edit=_edit_topic(TRAFFIC_LIGHTS_TOPIC, pb.TrafficLightStates, unknown_light, 30),
    )
    _both_reads(path, "channel /traffic_lights/state field states", "value 9 is not a TrafficLightStatus")


def test_bad_metadata(small_log_path, tmp_path):
    def newer(values):
        return {**values, "format_version": "3.0"}

    path = rewrite(small_log_path, tmp_path / "v3.mcap", edit_metadata=newer)
    _both_reads(path, "metadata format_version", "'3.0' is not supported")

    def no_licence(values):
        return {k: v for k, v in values.items() if k != "licence"}

    path = rewrite(small_log_path, tmp_path / "licence.mcap", edit_metadata=no_licence)
    _both_reads(path, "metadata licence", "missing")

    def renamed(values):
        return {**values, "log_name": "someone-else"}

    path = rewrite(small_log_path, tmp_path / "renamed.mcap", edit_metadata=renamed)
    _both_reads(path, "channel /log/header field log_name", "differs from the metadata's 'someone-else'")


@pytest.mark.parametrize(
    ("token", "problem"),
    [
        ("straight-000001.0031", r"not a scene token of the log \(tokens: ticks 15..45 every 5\)"),
        ("straight-000001.0050", "not a scene token"),
        ("other-log.0030", "is not from log 'straight-000001'"),
        ("no-tick-here", "not a scene token"),
    ],
)
def test_token_not_in_log(small_log_path, token, problem):
    _assert_error(lambda: read_scene(small_log_path, token), small_log_path, "^token$", problem)


def test_cli_prints_one_line_and_exits_1(small_log_path, tmp_path, capsys, monkeypatch):
    from navsim_lite.cli import main
    from navsim_lite.cli.app import app

    monkeypatch.setattr(app, "registered_commands", list(app.registered_commands))

    @app.command("read-log-for-test")
    def read_log_command(path: str):
        read_log(path)

    broken = tmp_path / "broken.mcap"
    broken.write_bytes(small_log_path.read_bytes()[:1000])
    assert main(["read-log-for-test", str(broken)]) == 1
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith(f"error: {broken}: file: truncated or corrupt MCAP")
    assert "Traceback" not in err
    assert main(["read-log-for-test", str(small_log_path)]) == 0


@pytest.mark.parametrize(
    ("change", "where", "problem"),
    [
        (
            lambda header: setattr(header.vehicle, "width", math.nan),
            r"vehicle\.width$",
            "is nan, expected a finite",
        ),
        (lambda header: setattr(header.vehicle, "wheel_base", -3.0), r"vehicle\.wheel_base$", "is -3.0"),
        (lambda header: header.ClearField("vehicle"), r"field vehicle$", "missing"),
    ],
)
def test_bad_vehicle_parameters_in_the_header(small_log_path, tmp_path, change, where, problem):
    path = rewrite(
        small_log_path, tmp_path / "vehicle.mcap", edit=_edit_topic(HEADER_TOPIC, pb.LogHeader, change)
    )
    _both_reads(path, where, problem)


def test_a_schema_with_the_right_name_and_a_garbage_descriptor(small_log_path, tmp_path):
    schema = ("navsim_lite.TrackStates", b"\xff\x00garbage")
    path = rewrite(small_log_path, tmp_path / "schema.mcap", schema_of={TRACKS_TOPIC: schema})
    _both_reads(path, "channel /tracks/state", "its descriptor does not describe navsim_lite.TrackStates")
