"""Rerun recordings (.rrd) of one token: its map, the logged objects and ego over the 4 s horizon, and
every run's plan, saved to a file (no viewer is started; open it with ``rerun FILE.rrd``)."""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path

import numpy as np

from navsim_lite.errors import NavsimLiteError
from navsim_lite.geometry.boxes import corners_of_boxes, ego_box
from navsim_lite.geometry.se2 import relative_to_absolute
from navsim_lite.scene import Scene

HORIZON_TICKS = 40  # 4 s at 10 Hz
PLAN_COLORS = [(31, 119, 180), (255, 127, 14), (44, 160, 44), (214, 39, 40), (148, 103, 189), (140, 86, 75)]


def _closed(corners: np.ndarray) -> np.ndarray:
    return np.concatenate([corners, corners[..., :1, :]], axis=-2)


def record_token(
    scene: Scene, plans: Mapping[str, np.ndarray], path: Path, application_id: str = "navsim-lite"
) -> Path:
    """Write ``path`` (.rrd): static map, per-tick boxes on the ``time`` timeline (seconds from the
    current frame), the human future and each plan ``(N, 3)`` (ego frame) in the global frame."""
    try:
        import rerun as rr
    except ImportError:
        raise NavsimLiteError(
            "rerun recordings need the optional rerun-sdk: pip install 'navsim-lite[recording]'"
        ) from None

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    stream = rr.RecordingStream(application_id, recording_id=scene.token)
    stream.save(path)
    lanes = list(scene.map.lanes.values())
    if lanes:
        stream.log(
            "map/lanes",
            rr.LineStrips2D(
                [_closed(lane.polygon.exterior) for lane in lanes], radii=0.05, colors=(150, 150, 150)
            ),
            static=True,
        )
        stream.log(
            "map/centerlines",
            rr.LineStrips2D([lane.centerline for lane in lanes], radii=0.03, colors=(200, 200, 120)),
            static=True,
        )
    origin = scene.current_pose
    human = relative_to_absolute(origin, scene.future_trajectory())
    stream.log(
        "plans/human_log",
        rr.LineStrips2D(
            [np.vstack([origin[:2], human[:, :2]])], radii=0.15, colors=(0, 0, 0), labels=["human log"]
        ),
        static=True,
    )
    for i, (label, poses) in enumerate(plans.items()):
        points = relative_to_absolute(origin, np.asarray(poses))
        stream.log(
            f"plans/{_entity(label)}",
            rr.LineStrips2D(
                [np.vstack([origin[:2], points[:, :2]])],
                radii=0.15,
                colors=PLAN_COLORS[i % len(PLAN_COLORS)],
                labels=[label],
            ),
            static=True,
        )
    last = min(scene.current_index + HORIZON_TICKS, len(scene.timestamps_us) - 1)
    for index in range(scene.current_index, last + 1):
        stream.set_time("time", duration=(index - scene.current_index) * 0.1)
        present = np.flatnonzero(scene.tracks.valid[index])
        boxes = scene.tracks.boxes(index)[present]
        stream.log(
            "objects",
            rr.LineStrips2D(
                list(_closed(corners_of_boxes(boxes))),
                radii=0.06,
                labels=[str(t) for t in scene.tracks.tokens[present]],
            ),
        )
        ego = corners_of_boxes(ego_box(scene.ego.poses[index], scene.vehicle))
        stream.log("ego", rr.LineStrips2D([_closed(ego)], radii=0.08, colors=(220, 0, 0)))
    stream.flush()
    return path


def _entity(label: str) -> str:
    return "".join(c if c.isalnum() or c in "-_" else "_" for c in label)
