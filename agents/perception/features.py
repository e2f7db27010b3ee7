"""Feature builders the learned agents share (agents.md §3.1 and §8.1, scaled down): the front camera, a
LiDAR height histogram in the bird's-eye view and TransFuser's 8-d ego status.

Each builder reads only the agent's own inputs (current-frame sensors through `load_sensors`, ego
status), so features are the same at training and at evaluation time; their ``name`` and ``version`` key
the feature cache (`navsim_lite.training.feature_cache`), where the agents that share a builder share its
arrays.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, ClassVar

import numpy as np

from navsim_lite.agent import FeatureBuilder
from navsim_lite.errors import InputError
from navsim_lite.scene import AgentInput

if TYPE_CHECKING:  # pragma: no cover
    from navsim_lite.sensors import SensorFrame

CAMERA_SHAPE = (3, 64, 256)  # channels, rows, columns
LIDAR_EXTENT_M = 32.0  # the histogram covers x and y in [-32, 32) m
LIDAR_PIXELS = 64  # 1 px/m
LIDAR_MIN_Z_M = 0.2  # NAVSIM keeps returns above the ground plane only (use_ground_plane=False)
LIDAR_MAX_Z_M = 100.0
LIDAR_MAX_COUNT = 5


# The camera and LiDAR builders of one token share one frame: rendering a tick casts the rays of both
# sensors anyway, so loading them separately would render every frame twice. Keyed on the AgentInput
# object itself (held here, so its id cannot be reused): the same object always has the same frame.
_last_frame: list = [None, None]  # [agent input, its current SensorFrame]


def current_frame(agent_input: AgentInput) -> SensorFrame:
    """Camera and LiDAR of ``agent_input``'s current frame (`load_sensors` with ``history=[-1]``)."""
    if _last_frame[0] is not agent_input:
        from navsim_lite.sensors import load_sensors

        (frame,) = load_sensors(agent_input, history=[-1], camera=True, lidar=True)
        _last_frame[:] = [agent_input, frame]
    return _last_frame[1]


class CameraFeatures(FeatureBuilder):
    """``camera (3, 64, 256) uint8``: the front camera at the current frame, channel-first RGB 0..255
    (models scale by 1/255, as NAVSIM's ``ToTensor`` does)."""

    name: ClassVar[str] = "camera_front"

    def compute_features(self, agent_input: AgentInput) -> dict[str, np.ndarray]:
        image = current_frame(agent_input).camera.image
        if image.shape != (*CAMERA_SHAPE[1:], 3):
            raise InputError(
                f"token {agent_input.token}: the front camera is {image.shape[1]}x{image.shape[0]} pixels, "
                f"the camera feature needs {CAMERA_SHAPE[2]}x{CAMERA_SHAPE[1]} (the default sensor rig)"
            )
        return {"camera": np.ascontiguousarray(image.transpose(2, 0, 1))}


class LidarBevFeatures(FeatureBuilder):
    """``lidar_bev (1, 64, 64) float32``: the current sweep's returns with 0.2 m < z < 100 m counted in
    1 m cells over x, y in [-32, 32) m, clipped at 5 and divided by 5 (NAVSIM's histogram at a quarter of
    its resolution). Row i covers x in [-32 + i, -31 + i) (forward grows the row), column j covers
    y in [-32 + j, -31 + j) (left grows the column)."""

    name: ClassVar[str] = "lidar_bev"

    def compute_features(self, agent_input: AgentInput) -> dict[str, np.ndarray]:
        return {"lidar_bev": lidar_histogram(current_frame(agent_input).lidar.xyz)}


def lidar_histogram(xyz: np.ndarray) -> np.ndarray:
    """The `LidarBevFeatures` histogram ``(1, 64, 64)`` of ego-frame points ``(N, 3)``."""
    xyz = np.asarray(xyz, dtype=np.float64)
    above = (xyz[:, 2] > LIDAR_MIN_Z_M) & (xyz[:, 2] < LIDAR_MAX_Z_M)
    cells = np.floor(xyz[above, :2] + LIDAR_EXTENT_M).astype(np.int64)  # (row, column) = (x, y) + 32
    inside = ((cells >= 0) & (cells < LIDAR_PIXELS)).all(axis=1)
    counts = np.bincount(
        cells[inside, 0] * LIDAR_PIXELS + cells[inside, 1], minlength=LIDAR_PIXELS * LIDAR_PIXELS
    )
    levels = np.minimum(counts, LIDAR_MAX_COUNT) / LIDAR_MAX_COUNT
    # Rounded to float16 precision (0.2 -> 0.19995): the cache then keeps these values in two bytes
    # without changing them, so cached and freshly built features are the same numbers.
    levels = levels.astype(np.float16).astype(np.float32)
    return levels.reshape(1, LIDAR_PIXELS, LIDAR_PIXELS)


class StatusFeatures(FeatureBuilder):
    """``status (8,) float32``: driving command one-hot (left, straight, right, unknown), velocity (2) and
    acceleration (2) of the current frame in the ego frame, in TransFuser's order (command first)."""

    name: ClassVar[str] = "status_transfuser"

    def compute_features(self, agent_input: AgentInput) -> dict[str, np.ndarray]:
        current = agent_input.current
        vector = np.concatenate([current.driving_command, current.velocity, current.acceleration])
        return {"status": vector.astype(np.float32)}


def shared_feature_builders() -> list[FeatureBuilder]:
    """The feature builders every learned agent uses: camera, LiDAR BEV, status."""
    return [CameraFeatures(), LidarBevFeatures(), StatusFeatures()]


__all__ = [
    "CameraFeatures",
    "LidarBevFeatures",
    "StatusFeatures",
    "current_frame",
    "lidar_histogram",
    "shared_feature_builders",
]
