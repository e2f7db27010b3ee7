"""Foxglove messages that make a log viewable as is: map outlines, the ego transform and track boxes.

Readers never decode these; they duplicate data channels for display only.
"""

from __future__ import annotations

import math

import numpy as np
from foxglove_schemas_protobuf.Color_pb2 import Color
from foxglove_schemas_protobuf.CubePrimitive_pb2 import CubePrimitive
from foxglove_schemas_protobuf.FrameTransform_pb2 import FrameTransform
from foxglove_schemas_protobuf.LinePrimitive_pb2 import LinePrimitive
from foxglove_schemas_protobuf.Point3_pb2 import Point3
from foxglove_schemas_protobuf.Pose_pb2 import Pose
from foxglove_schemas_protobuf.Quaternion_pb2 import Quaternion
from foxglove_schemas_protobuf.SceneEntity_pb2 import SceneEntity
from foxglove_schemas_protobuf.SceneUpdate_pb2 import SceneUpdate
from foxglove_schemas_protobuf.Vector3_pb2 import Vector3
from google.protobuf.duration_pb2 import Duration
from google.protobuf.timestamp_pb2 import Timestamp

from navsim_lite.io.channels import EGO_FRAME, MAP_FRAME
from navsim_lite.scene.map import BoundaryType, Map, MapLayer, Polygon
from navsim_lite.scene.tracks import TrackType
from navsim_lite.scene.vehicle import VehicleParameters

LAYER_COLORS = {
    MapLayer.ROADBLOCK: Color(r=0.55, g=0.55, b=0.6, a=1.0),
    MapLayer.ROADBLOCK_CONNECTOR: Color(r=0.45, g=0.45, b=0.55, a=1.0),
    MapLayer.INTERSECTION: Color(r=0.9, g=0.6, b=0.2, a=1.0),
    MapLayer.CARPARK_AREA: Color(r=0.3, g=0.5, b=0.9, a=1.0),
    MapLayer.WALKWAYS: Color(r=0.4, g=0.8, b=0.4, a=1.0),
    MapLayer.CROSSWALK: Color(r=1.0, g=1.0, b=1.0, a=1.0),
    MapLayer.STOP_LINE: Color(r=0.95, g=0.2, b=0.2, a=1.0),
    MapLayer.DRIVABLE_AREA: Color(r=0.6, g=0.6, b=0.6, a=1.0),
}
CENTERLINE_COLOR = Color(r=0.3, g=0.7, b=1.0, a=0.5)
MARKING_COLORS = {
    BoundaryType.SOLID: Color(r=1.0, g=1.0, b=1.0, a=1.0),
    BoundaryType.DASHED: Color(r=0.8, g=0.8, b=0.8, a=0.6),
}
TRACK_COLORS = {
    TrackType.VEHICLE: Color(r=0.2, g=0.6, b=1.0, a=0.8),
    TrackType.PEDESTRIAN: Color(r=1.0, g=0.4, b=0.7, a=0.8),
    TrackType.BICYCLE: Color(r=0.6, g=1.0, b=0.3, a=0.8),
}
STATIC_COLOR = Color(r=1.0, g=0.6, b=0.0, a=0.8)
EGO_COLOR = Color(r=1.0, g=0.2, b=0.2, a=0.8)


def timestamp(time_us: int) -> Timestamp:
    seconds, micros = divmod(int(time_us), 1_000_000)
    return Timestamp(seconds=seconds, nanos=micros * 1000)


def _yaw(heading: float) -> Quaternion:
    return Quaternion(x=0.0, y=0.0, z=math.sin(heading / 2.0), w=math.cos(heading / 2.0))


def _line(points: np.ndarray, kind, color: Color, thickness: float) -> LinePrimitive:
    return LinePrimitive(
        type=kind,
        thickness=thickness,
        scale_invariant=True,
        points=[Point3(x=float(x), y=float(y), z=0.0) for x, y in points],
        color=color,
    )


def _rings(polygon: Polygon, color: Color) -> list[LinePrimitive]:
    return [_line(ring, LinePrimitive.LINE_LOOP, color, 1.5) for ring in polygon.rings]


def map_scene(semantic_map: Map, time_us: int) -> SceneUpdate:
    """Outlines of roadblocks and areas (holes included), lane centrelines and painted boundaries."""
    stamp = timestamp(time_us)
    update = SceneUpdate()
    for element_id, layer, polygon in (
        *((rb.id, rb.layer, rb.polygon) for rb in semantic_map.roadblocks.values()),
        *((a.id, a.layer, a.polygon) for a in semantic_map.areas.values()),
    ):
        update.entities.append(
            SceneEntity(
                timestamp=stamp,
                frame_id=MAP_FRAME,
                id=f"{layer.value}/{element_id}",
                lines=_rings(polygon, LAYER_COLORS[layer]),
            )
        )
    for lane in semantic_map.lanes.values():
        lines = [_line(lane.centerline, LinePrimitive.LINE_STRIP, CENTERLINE_COLOR, 1.0)]
        for boundary, marking in (
            (lane.left_boundary, lane.left_boundary_type),
            (lane.right_boundary, lane.right_boundary_type),
        ):
            if marking in MARKING_COLORS:
                lines.append(_line(boundary, LinePrimitive.LINE_STRIP, MARKING_COLORS[marking], 2.0))
        update.entities.append(
            SceneEntity(timestamp=stamp, frame_id=MAP_FRAME, id=f"{lane.layer.value}/{lane.id}", lines=lines)
        )
    return update


def ego_transform(time_us: int, x: float, y: float, heading: float) -> FrameTransform:
    return FrameTransform(
        timestamp=timestamp(time_us),
        parent_frame_id=MAP_FRAME,
        child_frame_id=EGO_FRAME,
        translation=Vector3(x=float(x), y=float(y), z=0.0),
        rotation=_yaw(float(heading)),
    )


def _cube(
    x: float, y: float, heading: float, length: float, width: float, height: float, color: Color
) -> CubePrimitive:
    return CubePrimitive(
        pose=Pose(position=Vector3(x=x, y=y, z=height / 2.0), orientation=_yaw(heading)),
        size=Vector3(x=length, y=width, z=height),
        color=color,
    )


_BOX_FIELDS = ("x", "y", "heading", "length", "width", "height")
# Boxes live for one tick only: a track that disappears must not linger in the viewer.
_BOX_LIFETIME = Duration(nanos=100_000_000)


def boxes_scene(
    time_us: int,
    track_tokens: np.ndarray,
    track_types: np.ndarray,
    columns: dict[str, np.ndarray],
    valid: np.ndarray,
    vehicle: VehicleParameters,
) -> SceneUpdate:
    """One cube per valid track at one tick (``columns[name]`` are ``(N,)``) plus the ego box."""
    stamp = timestamp(time_us)
    update = SceneUpdate()
    rows = np.flatnonzero(valid)
    # Python floats and ints of the whole tick at once (a synthetic town has ~30 boxes a tick, 200 ticks)
    values = zip(*(columns[name][rows].tolist() for name in _BOX_FIELDS), strict=True)
    for i, box, kind in zip(rows.tolist(), values, track_types[rows].tolist(), strict=True):
        cube = _cube(*box, TRACK_COLORS.get(TrackType(kind), STATIC_COLOR))
        update.entities.add(
            timestamp=stamp, frame_id=MAP_FRAME, id=str(track_tokens[i]), lifetime=_BOX_LIFETIME, cubes=[cube]
        )
    ego = _cube(
        vehicle.rear_axle_to_center, 0.0, 0.0, vehicle.length, vehicle.width, vehicle.height, EGO_COLOR
    )
    update.entities.append(
        SceneEntity(timestamp=stamp, frame_id=EGO_FRAME, id="ego", frame_locked=True, cubes=[ego])
    )
    return update
