"""The pictures of ``navsim-lite scenes render``: camera, LiDAR from above, the sensors' world from
above, and all of them side by side."""

from __future__ import annotations

import os
from pathlib import Path

from PIL import Image

from navsim_lite.scene.log import Log
from navsim_lite.scene.scene import AgentInput
from navsim_lite.sensors.bev import lidar_bev, side_by_side, world_bev
from navsim_lite.sensors.loader import load_sensors, read_log_cached, renderer_for


def sensor_views(
    agent_input: AgentInput, extent_m: float = 40.0, log: Log | None = None
) -> dict[str, Image.Image]:
    """``camera``, ``lidar`` (bird's-eye, ego frame, forward up) and ``world`` (the rendered world from
    above: roads, markings, clutter, boxes, camera field of view) at the current frame."""
    frame = load_sensors(agent_input, history=[-1], log=log)[0]
    if log is None:
        log = read_log_cached(agent_input.sensors.log_path)
    renderer = renderer_for(log)
    lidar = lidar_bev(frame.lidar, extent_m=extent_m)
    lidar.ego(log.vehicle)
    world = world_bev(renderer.caster(frame.tick).mesh, extent_m=extent_m)
    world.camera_fov(renderer.rig.camera, extent_m)
    world.ego(log.vehicle)
    return {"camera": Image.fromarray(frame.camera.image), "lidar": lidar.image, "world": world.image}


def write_views(
    views: dict[str, Image.Image], out_dir: str | os.PathLike, token: str, panel_px: int = 512
) -> list[Path]:
    """``TOKEN_NAME.png`` for every view and ``TOKEN.png``: the camera enlarged on top, the other views
    (scaled to ``panel_px`` squares) in a row beneath it."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    panels = [_fit(image, panel_px) for name, image in views.items() if name != "camera"]
    camera = views["camera"]
    scale = max(1, (panel_px * len(panels)) // camera.width)
    pictures = {f"{token}_{name}.png": image for name, image in views.items()}
    pictures[f"{token}.png"] = side_by_side(camera, panels, camera_scale=scale)
    paths = []
    for name, image in pictures.items():
        paths.append(_save_png(image, out_dir / name))
    return paths


def _fit(image: Image.Image, size: int) -> Image.Image:
    """Scale to fit a ``size`` square, keeping the aspect, on a dark background."""
    image = image.convert("RGB")
    ratio = size / max(image.size)
    resized = image.resize(
        (max(1, round(image.width * ratio)), max(1, round(image.height * ratio))), Image.LANCZOS
    )
    square = Image.new("RGB", (size, size), (24, 24, 28))
    square.paste(resized, ((size - resized.width) // 2, (size - resized.height) // 2))
    return square


def _save_png(image: Image.Image, path: Path) -> Path:
    from navsim_lite.io.atomic import atomic_write

    with atomic_write(path) as stream:  # 0644, as any other output (mkstemp alone gives 0600)
        image.save(stream, format="PNG")
    return path
