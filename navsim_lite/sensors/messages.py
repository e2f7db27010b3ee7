"""Sensor frames <-> Foxglove messages: camera as ``foxglove.CompressedImage`` (PNG), LiDAR as
``foxglove.PointCloud`` (x, y, z float32, intensity and ring uint8, packed: 14 bytes a point, ego frame);
the camera's ``foxglove.CameraCalibration`` and its ``foxglove.FrameTransform`` on the ego, with which
Foxglove places the image."""

from __future__ import annotations

import io

import numpy as np
from foxglove_schemas_protobuf.CameraCalibration_pb2 import CameraCalibration
from foxglove_schemas_protobuf.CompressedImage_pb2 import CompressedImage
from foxglove_schemas_protobuf.FrameTransform_pb2 import FrameTransform
from foxglove_schemas_protobuf.PackedElementField_pb2 import PackedElementField
from foxglove_schemas_protobuf.PointCloud_pb2 import PointCloud
from google.protobuf.timestamp_pb2 import Timestamp
from PIL import Image

from navsim_lite.errors import InputError
from navsim_lite.sensors.calibration import CameraConfig
from navsim_lite.sensors.lidar import LidarPoints

CAMERA_FRAME_ID = "camera_front"
LIDAR_FRAME_ID = "base_link"  # points are in the ego frame (the log's Foxglove ego frame)
PNG_COMPRESS_LEVEL = 6

_POINT_DTYPE = np.dtype([("x", "<f4"), ("y", "<f4"), ("z", "<f4"), ("intensity", "u1"), ("ring", "u1")])
_NUMERIC = {
    PackedElementField.UINT8: "|u1",
    PackedElementField.INT8: "|i1",
    PackedElementField.UINT16: "<u2",
    PackedElementField.INT16: "<i2",
    PackedElementField.UINT32: "<u4",
    PackedElementField.INT32: "<i4",
    PackedElementField.FLOAT32: "<f4",
    PackedElementField.FLOAT64: "<f8",
}
_FIELD_TYPES = {v: k for k, v in _NUMERIC.items()}


def timestamp(time_us: int) -> Timestamp:
    seconds, micros = divmod(int(time_us), 1_000_000)
    return Timestamp(seconds=seconds, nanos=micros * 1000)


def timestamp_us(stamp: Timestamp) -> int:
    return int(stamp.seconds) * 1_000_000 + int(stamp.nanos) // 1000


def encode_png(image: np.ndarray) -> bytes:
    buffer = io.BytesIO()
    Image.fromarray(np.ascontiguousarray(image, dtype=np.uint8)).save(
        buffer, format="PNG", compress_level=PNG_COMPRESS_LEVEL
    )
    return buffer.getvalue()


def camera_to_message(image: np.ndarray, time_us: int, frame_id: str = CAMERA_FRAME_ID) -> CompressedImage:
    """``(H, W, 3)`` uint8 RGB -> PNG CompressedImage."""
    return CompressedImage(
        timestamp=timestamp(time_us), frame_id=frame_id, data=encode_png(image), format="png"
    )


def camera_calibration_message(
    camera: CameraConfig, time_us: int, frame_id: str = CAMERA_FRAME_ID
) -> CameraCalibration:
    """The pinhole intrinsics in ROS's convention, which Foxglove follows (pixel centres at integers:
    our K puts them at integer + 0.5, so the principal point moves by half a pixel); no distortion."""
    k = camera.intrinsics.copy()
    k[:2, 2] -= 0.5
    projection = np.concatenate([k, np.zeros((3, 1))], axis=1)
    return CameraCalibration(
        timestamp=timestamp(time_us),
        frame_id=frame_id,
        width=camera.width,
        height=camera.height,
        distortion_model="plumb_bob",
        D=[0.0] * 5,
        K=k.reshape(-1).tolist(),
        R=np.eye(3).reshape(-1).tolist(),
        P=projection.reshape(-1).tolist(),
    )


def camera_transform_message(
    camera: CameraConfig, time_us: int, parent: str = LIDAR_FRAME_ID, frame_id: str = CAMERA_FRAME_ID
) -> FrameTransform:
    """The camera's optical frame (z forward, x right, y down) on the ego's rear axle."""
    pose = camera.sensor2ego
    message = FrameTransform(timestamp=timestamp(time_us), parent_frame_id=parent, child_frame_id=frame_id)
    message.translation.x, message.translation.y, message.translation.z = (float(v) for v in pose[:3, 3])
    w, x, y, z = _quaternion(pose[:3, :3])
    message.rotation.w, message.rotation.x, message.rotation.y, message.rotation.z = w, x, y, z
    return message


def _quaternion(rotation: np.ndarray) -> tuple[float, float, float, float]:
    """(w, x, y, z) of a rotation matrix (Shepperd's method: the largest of the four is solved first)."""
    r = rotation
    trace = float(np.trace(r))
    candidates = [trace, r[0, 0], r[1, 1], r[2, 2]]
    i = int(np.argmax(candidates))
    if i == 0:
        s = 2.0 * np.sqrt(1.0 + trace)
        q = (0.25 * s, (r[2, 1] - r[1, 2]) / s, (r[0, 2] - r[2, 0]) / s, (r[1, 0] - r[0, 1]) / s)
    elif i == 1:
        s = 2.0 * np.sqrt(1.0 + r[0, 0] - r[1, 1] - r[2, 2])
        q = ((r[2, 1] - r[1, 2]) / s, 0.25 * s, (r[0, 1] + r[1, 0]) / s, (r[0, 2] + r[2, 0]) / s)
    elif i == 2:
        s = 2.0 * np.sqrt(1.0 + r[1, 1] - r[0, 0] - r[2, 2])
        q = ((r[0, 2] - r[2, 0]) / s, (r[0, 1] + r[1, 0]) / s, 0.25 * s, (r[1, 2] + r[2, 1]) / s)
    else:
        s = 2.0 * np.sqrt(1.0 + r[2, 2] - r[0, 0] - r[1, 1])
        q = ((r[1, 0] - r[0, 1]) / s, (r[0, 2] + r[2, 0]) / s, (r[1, 2] + r[2, 1]) / s, 0.25 * s)
    return tuple(float(v) for v in q)


def message_to_camera(message: CompressedImage) -> np.ndarray:
    """CompressedImage (PNG or JPEG) -> ``(H, W, 3)`` uint8 RGB."""
    try:
        with Image.open(io.BytesIO(message.data)) as image:
            return np.asarray(image.convert("RGB"))
    except OSError as error:
        raise InputError(
            f"camera message at {timestamp_us(message.timestamp)} us: cannot decode {message.format!r} image ({error})"
        ) from None


def lidar_to_message(points: LidarPoints, time_us: int, frame_id: str = LIDAR_FRAME_ID) -> PointCloud:
    packed = np.empty(len(points), dtype=_POINT_DTYPE)
    packed["x"], packed["y"], packed["z"] = points.xyz[:, 0], points.xyz[:, 1], points.xyz[:, 2]
    packed["intensity"] = points.intensity
    packed["ring"] = points.ring
    fields = [
        PackedElementField(
            name=name, offset=_POINT_DTYPE.fields[name][1], type=_FIELD_TYPES[_POINT_DTYPE[name].str]
        )
        for name in _POINT_DTYPE.names
    ]
    message = PointCloud(
        timestamp=timestamp(time_us),
        frame_id=frame_id,
        point_stride=_POINT_DTYPE.itemsize,
        fields=fields,
        data=packed.tobytes(),
    )
    message.pose.orientation.w = 1.0
    return message


def message_to_lidar(message: PointCloud) -> LidarPoints:
    """PointCloud with float x, y, z (and optional intensity, ring) fields at any offsets -> `LidarPoints`."""
    where = f"lidar message at {timestamp_us(message.timestamp)} us"
    stride = int(message.point_stride)
    if stride <= 0 or len(message.data) % stride:
        raise InputError(
            f"{where}: {len(message.data)} data bytes are not a multiple of point_stride {stride}"
        )
    columns = {}
    for field in message.fields:
        if field.type not in _NUMERIC:
            raise InputError(f"{where}: field {field.name!r} has unsupported type {field.type}")
        columns[field.name] = (_NUMERIC[field.type], int(field.offset))
    missing = [name for name in ("x", "y", "z") if name not in columns]
    if missing:
        raise InputError(f"{where}: no field {missing[0]!r} (fields: {', '.join(columns) or 'none'})")
    dtype = np.dtype(
        {
            "names": list(columns),
            "formats": [t for t, _ in columns.values()],
            "offsets": [o for _, o in columns.values()],
            "itemsize": stride,
        }
    )
    data = np.frombuffer(message.data, dtype=dtype)
    xyz = np.stack([data["x"], data["y"], data["z"]], axis=1).astype(np.float32)
    intensity = _as_uint8(data["intensity"]) if "intensity" in columns else np.zeros(len(data), np.uint8)
    ring = data["ring"].astype(np.uint8) if "ring" in columns else np.zeros(len(data), np.uint8)
    return LidarPoints(xyz=xyz, intensity=intensity, ring=ring)


def _as_uint8(values: np.ndarray) -> np.ndarray:
    """Intensity of other writers: floats in [0, 1] are scaled, integers clipped to 0..255."""
    if np.issubdtype(values.dtype, np.floating):
        scale = 255.0 if len(values) and float(np.nanmax(values)) <= 1.0 else 1.0
        return np.clip(np.round(np.nan_to_num(values) * scale), 0, 255).astype(np.uint8)
    return np.clip(values, 0, 255).astype(np.uint8)
