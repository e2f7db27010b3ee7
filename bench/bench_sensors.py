"""Sensor rendering speed with and without embreex, and sensor bytes per frame in the MCAP file.

    .venv/bin/python bench/bench_sensors.py [--frames 20]

The scene is the four-way junction of tests/fixtures/roads.py (roads, walkways, crosswalks, clutter,
three road users). Camera timings include building the tick's world and its ray caster.
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from navsim_lite.io import CAMERA_TOPIC, LIDAR_TOPIC, write_log  # noqa: E402
from navsim_lite.sensors import SensorRenderer, SensorRig, render_sensor_messages  # noqa: E402
from navsim_lite.sensors.camera import render_camera  # noqa: E402
from navsim_lite.sensors.lidar import render_lidar  # noqa: E402
from tests.fixtures.roads import car, intersection_map, log_on_map  # noqa: E402


def _log():
    objects = [car("a", -15.0, -1.75), car("b", 8.0, 1.75, np.pi), ("p", 1, 1.0, -5.5, 0.0, 0.5, 0.5, 1.7)]
    return log_on_map(
        intersection_map(), ego_start=(-40.0, -1.75, 0.0), ego_speed=5.0, objects=objects, name="bench-0001"
    )


def _time_per_frame(renderer: SensorRenderer, ticks, sensor: str) -> tuple[float, float]:
    """(wall, CPU) seconds per frame; CPU time (all threads) is the figure to trust on a busy machine."""
    vehicle = renderer.log.vehicle
    ego_box = (vehicle.front_length, vehicle.rear_length, vehicle.half_width, vehicle.height)
    start, cpu_start = time.perf_counter(), time.process_time()
    for tick in ticks:
        caster = renderer.caster(tick)
        if sensor == "camera":
            render_camera(caster, renderer.rig.camera, float(renderer.log.ego.heading[tick]))
        else:
            render_lidar(
                caster, caster.mesh.surface, renderer.rig.lidar, np.random.default_rng(tick), ego_box
            )
    return (time.perf_counter() - start) / len(ticks), (time.process_time() - cpu_start) / len(ticks)


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--frames", type=int, default=20, help="frames per embree measurement")
    args = parser.parse_args()
    log = _log()
    default = SensorRig.for_vehicle(log.vehicle)
    one_ray = replace(default, camera=replace(default.camera, supersampling=1))
    renderers = {
        (backend, name): SensorRenderer(log, rig=rig, backend=backend)
        for backend in ("embree", "triangle")
        for name, rig in (("default", default), ("1 ray/pixel", one_ray))
    }
    for renderer in renderers.values():
        renderer.static_world  # noqa: B018 - built once per log, not per frame
    ticks = list(range(args.frames))
    rays = {
        "camera": default.camera.width * default.camera.height,
        "lidar": default.lidar.beams * default.lidar.azimuth_steps,
    }
    print(f"world: {len(renderers['embree', 'default'].caster(0).mesh.faces)} triangles at tick 0")
    rows = [
        ("lidar 32x1024", "lidar", "default", rays["lidar"]),
        ("camera 256x64, 1 ray/pixel", "camera", "1 ray/pixel", rays["camera"]),
        ("camera 256x64, 3x3 rays/pixel (default)", "camera", "default", rays["camera"] * 9),
    ]
    print(f"load average at start: {os.getloadavg()[0]:.1f} on {os.cpu_count()} cores")
    print(f"{'frames/s (wall | CPU)':42s} {'embree':>15s} {'trimesh ray_triangle':>22s} {'CPU ratio':>10s}")
    for label, sensor, rig_name, ray_count in rows:
        wall, cpu = _time_per_frame(renderers["embree", rig_name], ticks, sensor)
        line = f"{label:42s} {1 / wall:6.1f} | {1 / cpu:6.1f}"
        if ray_count <= 40_000:  # the pure-Python backend takes seconds per frame: one is enough
            slow_wall, slow_cpu = _time_per_frame(renderers["triangle", rig_name], ticks[:1], sensor)
            line += f" {1 / slow_wall:9.3f} | {1 / slow_cpu:9.3f} {slow_cpu / cpu:9.0f}x"
        print(line)
        print(f"{'':42s} {ray_count / cpu / 1e6:6.2f} M rays per CPU-second with embree")

    messages = render_sensor_messages(log)
    frames = len(messages) // 2
    with tempfile.TemporaryDirectory() as tmp:
        bare = write_log(_log(), Path(tmp) / "bare.mcap")
        bare_size = os.path.getsize(bare)
        stored = write_log(log, Path(tmp) / "stored.mcap", sensors=messages)
        extra = os.path.getsize(stored) - bare_size
    png = np.mean([len(m.message.data) for m in messages if m.topic == CAMERA_TOPIC])
    cloud = np.mean([len(m.message.data) for m in messages if m.topic == LIDAR_TOPIC])
    print(f"MCAP: {frames} frames with sensors add {extra / frames / 1024:.1f} KiB per frame (zstd chunks)")
    print(f"      camera PNG {png / 1024:.1f} KiB, point cloud {cloud / 1024:.1f} KiB uncompressed per frame")
    print(f"      log without sensors: {bare_size / 1024:.1f} KiB for {log.num_ticks} ticks")


if __name__ == "__main__":
    main()
