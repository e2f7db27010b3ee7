"""Determinism, Foxglove messages, stored and on-demand frames, the loader's history-only rule, the CLI."""

from __future__ import annotations

import numpy as np
import pytest

from navsim_lite.cli import main
from navsim_lite.errors import InputError
from navsim_lite.io import CAMERA_TOPIC, LIDAR_TOPIC, SceneSet, write_log
from navsim_lite.sensors import (
    SensorRenderer,
    SensorRig,
    attach_calibration,
    camera_to_message,
    lidar_to_message,
    load_sensors,
    message_to_camera,
    message_to_lidar,
    register_log,
    render_sensor_messages,
)
from navsim_lite.sensors.calibration import CameraConfig, rig_of_log
from tests.fixtures.roads import car, intersection_map, log_on_map


def _junction_log(seed=7, name="junction-0001"):
    objects = [car("a", -15.0, -1.75), car("b", 8.0, 1.75, np.pi), ("p", 1, 1.0, -5.5, 0.0, 0.5, 0.5, 1.7)]
    return log_on_map(
        intersection_map(),
        ego_start=(-40.0, -1.75, 0.0),
        ego_speed=5.0,
        objects=objects,
        seed=seed,
        name=name,
    )


def _same_frame(a, b) -> bool:
    return np.array_equal(a.camera.image, b.camera.image) and a.lidar.equals(b.lidar)


def test_rendering_is_deterministic_for_a_seed_and_changes_with_it():
    first = SensorRenderer(_junction_log()).render(20)
    again = SensorRenderer(_junction_log()).render(20)
    assert _same_frame(first, again)
    assert np.array_equal(first.camera.depth, again.camera.depth, equal_nan=True)
    other_seed = SensorRenderer(_junction_log(seed=8)).render(20)  # other clutter, other noise
    assert not np.array_equal(first.camera.image, other_seed.camera.image)
    assert not first.lidar.equals(other_seed.lidar)


def test_messages_round_trip_exactly():
    frame = SensorRenderer(_junction_log()).render(20)
    image = message_to_camera(camera_to_message(frame.camera.image, frame.timestamp_us))
    assert np.array_equal(image, frame.camera.image)
    message = lidar_to_message(frame.lidar, frame.timestamp_us)
    assert message.point_stride == 14 and len(message.data) == 14 * len(frame.lidar)
    assert message_to_lidar(message).equals(frame.lidar)


def test_calibration_is_stored_in_the_metadata_and_read_back():
    log = _junction_log()
    rig = SensorRig(camera=CameraConfig(width=128, height=32, horizontal_fov_deg=90.0))
    attach_calibration(log, rig)
    stored = log.metadata.extra["sensors"]
    assert stored["camera_front"]["intrinsics"][0][0] == pytest.approx(64.0)  # (128 / 2) / tan(45 deg)
    assert rig_of_log(log) == rig
    assert SensorRenderer(log).render(0, lidar=False).camera.image.shape == (32, 128, 3)
    stored["camera_front"]["config"]["bogus"] = 1
    with pytest.raises(InputError, match="bogus"):
        rig_of_log(log)


@pytest.fixture(scope="module")
def scene_dirs(tmp_path_factory):
    """The same log written with stored sensors and without."""
    root = tmp_path_factory.mktemp("scenes")
    log = _junction_log()
    write_log(log, root / "stored" / "junction-0001.mcap", sensors=render_sensor_messages(log))
    write_log(_junction_log(), root / "bare" / "junction-0001.mcap")
    return root


def test_stored_frames_equal_frames_rendered_on_demand(scene_dirs, tmp_path):
    token = "junction-0001.0020"
    with SceneSet(scene_dirs / "stored") as stored_set, SceneSet(scene_dirs / "bare") as bare_set:
        stored_input, bare_input = stored_set.agent_input(token), bare_set.agent_input(token)
    stored = load_sensors(stored_input)
    assert stored[0].camera.depth is None  # read from the file, not rendered
    rendered = load_sensors(bare_input, cache_dir=tmp_path)
    cached = load_sensors(bare_input, cache_dir=tmp_path)
    assert len(list(tmp_path.rglob("*.npz"))) == 4
    assert [f.tick for f in stored] == [5, 10, 15, 20] == [f.tick for f in rendered]
    for a, b, c in zip(stored, rendered, cached, strict=True):
        assert _same_frame(a, b) and _same_frame(b, c)


def test_only_history_ticks_can_be_loaded(scene_dirs):
    with SceneSet(scene_dirs / "bare") as scene_set:
        agent_input = scene_set.agent_input("junction-0001.0020")
    assert agent_input.sensors.ticks[-1] == 20
    (current,) = load_sensors(agent_input, history=[-1], lidar=False)
    assert current.tick == 20 and current.lidar is None
    with pytest.raises(InputError, match="future frames are never loaded"):
        load_sensors(agent_input, history=[4])


def test_in_memory_logs_load_once_registered():
    log = _junction_log(name="memory-0001")
    agent_input = log.agent_input("memory-0001.0020")
    with pytest.raises(InputError, match="register_log"):
        load_sensors(agent_input)
    register_log(log)
    (frame,) = load_sensors(agent_input, history=[-1])
    assert _same_frame(frame, SensorRenderer(log).render(20))


def test_stored_messages_cover_the_frame_ticks(scene_dirs):
    from navsim_lite.io import read_sensor_messages

    path = scene_dirs / "stored" / "junction-0001.mcap"
    cameras = read_sensor_messages(path, CAMERA_TOPIC, 0, 10**12)
    lidars = read_sensor_messages(path, LIDAR_TOPIC, 0, 10**12)
    log = _junction_log()
    assert [t for t, _ in cameras] == [t for t, _ in lidars] == log.timestamps_us[::5].tolist()


def test_cli_render_writes_the_pictures(scene_dirs, tmp_path, capsys):
    from PIL import Image

    assert (
        main(
            [
                "scenes",
                "render",
                "junction-0001.0020",
                "--scenes",
                str(scene_dirs / "bare"),
                "--out",
                str(tmp_path),
            ]
        )
        == 0
    )
    names = sorted(p.name for p in tmp_path.glob("*.png"))
    assert names == [f"junction-0001.0020{s}.png" for s in ("", "_camera", "_lidar", "_scene", "_world")]
    # as readable as any other output (a bare mkstemp would leave them 0600)
    assert {(tmp_path / name).stat().st_mode & 0o777 for name in names} == {0o644}
    with Image.open(tmp_path / "junction-0001.0020.png") as combined:
        assert combined.size == (3 * 512, 6 * 64 + 512)  # camera x6 above three 512 px panels
    assert (
        main(
            [
                "scenes",
                "render",
                "junction-0001.0003",
                "--scenes",
                str(scene_dirs / "bare"),
                "--out",
                str(tmp_path),
            ]
        )
        == 1
    )
    assert "not a scene token" in capsys.readouterr().err


def test_foxglove_can_place_the_camera_image(scene_dirs):
    """Each image comes with the camera's calibration and its transform onto base_link (the frame the
    ego pose moves), both named by the image's frame_id; the header names the profile."""
    from foxglove_schemas_protobuf.CameraCalibration_pb2 import CameraCalibration
    from foxglove_schemas_protobuf.CompressedImage_pb2 import CompressedImage
    from foxglove_schemas_protobuf.FrameTransform_pb2 import FrameTransform
    from mcap.reader import make_reader

    from navsim_lite.io.channels import (
        CAMERA_CALIBRATION_TOPIC,
        EGO_FRAME,
        MCAP_PROFILE,
        SENSOR_TRANSFORMS_TOPIC,
    )

    decoders = {
        CAMERA_TOPIC: CompressedImage,
        CAMERA_CALIBRATION_TOPIC: CameraCalibration,
        SENSOR_TRANSFORMS_TOPIC: FrameTransform,
    }
    with (scene_dirs / "stored" / "junction-0001.mcap").open("rb") as stream:
        reader = make_reader(stream)
        assert reader.get_header().profile == MCAP_PROFILE
        by_time: dict[int, dict[str, object]] = {}
        for _, channel, message in reader.iter_messages(topics=list(decoders)):
            decoded = decoders[channel.topic].FromString(message.data)
            by_time.setdefault(message.log_time, {})[channel.topic] = decoded
    assert len(by_time) > 1  # every frame tick
    camera = CameraConfig()
    for time_ns, messages in by_time.items():
        # Foxglove's stamps are on the file's (wall) clock, as the log times
        assert {m.timestamp.ToNanoseconds() for m in messages.values()} == {time_ns}
        image = messages[CAMERA_TOPIC]
        calibration, transform = messages[CAMERA_CALIBRATION_TOPIC], messages[SENSOR_TRANSFORMS_TOPIC]
        assert calibration.frame_id == transform.child_frame_id == image.frame_id
        assert transform.parent_frame_id == EGO_FRAME
        assert (calibration.width, calibration.height) == (camera.width, camera.height)
        assert calibration.K[0] == pytest.approx(camera.focal_px)
        # the optical axis (z of the camera frame) points along the ego's x: forward
        q = transform.rotation
        optical_z_in_ego = [
            2 * (q.x * q.z + q.y * q.w),
            2 * (q.y * q.z - q.x * q.w),
            1 - 2 * (q.x**2 + q.y**2),
        ]
        assert optical_z_in_ego == pytest.approx([1.0, 0.0, 0.0])
        assert (transform.translation.x, transform.translation.z) == pytest.approx((camera.x, camera.z))


def test_the_runner_gives_an_agent_only_the_sensors_it_declares(tmp_path, monkeypatch):
    from navsim_lite.evaluation import EvaluationConfig, evaluate
    from navsim_lite.evaluation.sources import LogsSource
    from navsim_lite.registry import AgentSpec
    from navsim_lite.sensors import loader
    from tests.evaluation import helpers

    log = _junction_log(name="declared-0001")
    register_log(log)
    renders = []
    render = loader._rendered
    monkeypatch.setattr(
        loader, "_rendered", lambda log, tick, *rest: renders.append(tick) or render(log, tick, *rest)
    )

    def run(agent: str) -> list:
        helpers.SENSORS_SEEN.clear()
        config = EvaluationConfig(
            agent=AgentSpec(f"tests.evaluation.helpers:{agent}"), source=LogsSource([log]),
            scorer_factory=helpers.fake_scorer_factory, out_dir=tmp_path / agent, limit=2, progress=False,
        )  # fmt: skip
        evaluate(config)
        return list(helpers.SENSORS_SEEN)

    # no sensors declared: references that allow none (they still name the log), so loading refuses and
    # nothing is read or rendered
    seen = run("SensorSpyAgent")
    assert len(seen) == 2 and all(refs.frames == () and refs.log_name == log.name for _, refs, _ in seen)
    assert all(isinstance(loaded, InputError) and "asks for none" in str(loaded) for _, _, loaded in seen)
    assert renders == []
    # the current LiDAR sweep declared: that frame alone, without the camera
    seen = run("LidarSpyAgent")
    for token, refs, loaded in seen:
        (frame,) = loaded
        assert frame.tick == refs.ticks[-1] == int(token.split(".")[1])
        assert frame.lidar is not None and frame.camera is None
    assert renders == [refs.ticks[-1] for _, refs, _ in seen]
    _, refs, _ = seen[0]
    with pytest.raises(InputError, match="no camera in this agent input"):
        load_sensors(refs, camera=True)
    with pytest.raises(InputError, match="declares frames 3 only"):
        load_sensors(refs, history=[0])
