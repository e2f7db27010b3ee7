"""The channels of a navsim-lite scene log (.mcap) and the protobuf schema each one carries.

Readers decode only the *data* channels (our own schemas); the *view* channels hold Foxglove messages
so that a log opens in Foxglove as is, and the *sensor* channels are always registered, empty until a
sensor pipeline writes to them, so that adding sensors changes no format.
"""

from __future__ import annotations

from foxglove_schemas_protobuf.CameraCalibration_pb2 import CameraCalibration
from foxglove_schemas_protobuf.CompressedImage_pb2 import CompressedImage
from foxglove_schemas_protobuf.FrameTransform_pb2 import FrameTransform
from foxglove_schemas_protobuf.PointCloud_pb2 import PointCloud
from foxglove_schemas_protobuf.SceneUpdate_pb2 import SceneUpdate

from navsim_lite.io.schemas import navsim_lite_scene_log_pb2 as pb

# Bump the major version on any change that an older reader would misread. 2.0: the file's times are the
# log's timestamps plus the metadata's clock_origin_us (1.x: the timestamps themselves).
FORMAT_VERSION = "2.0"
READABLE_MAJOR_VERSIONS = ("1", "2")
METADATA_NAME = "navsim_lite"  # name of the MCAP metadata record
MCAP_PROFILE = "navsim-lite"  # the header's profile: what the channels and metadata follow (this module)
MESSAGE_ENCODING = "protobuf"

HEADER_TOPIC = "/log/header"
MAP_TOPIC = "/map"
EGO_TOPIC = "/ego/state"
TRACKS_TOPIC = "/tracks/state"
TRAFFIC_LIGHTS_TOPIC = "/traffic_lights/state"

MAP_VIEW_TOPIC = "/map/scene"
EGO_POSE_TOPIC = "/ego/pose"
BOXES_VIEW_TOPIC = "/tracks/boxes"

CAMERA_TOPIC = "/sensors/camera_front"
LIDAR_TOPIC = "/sensors/lidar_top"
# What Foxglove needs to place the image: the camera's intrinsics and its pose on the ego (base_link)
CAMERA_CALIBRATION_TOPIC = "/sensors/camera_front/calibration"
SENSOR_TRANSFORMS_TOPIC = "/sensors/transforms"

# Topic -> message class, in the order the writer registers them (this order is part of the byte layout).
DATA_CHANNELS = {
    HEADER_TOPIC: pb.LogHeader,
    MAP_TOPIC: pb.SemanticMap,
    EGO_TOPIC: pb.EgoState,
    TRACKS_TOPIC: pb.TrackStates,
    TRAFFIC_LIGHTS_TOPIC: pb.TrafficLightStates,
}
VIEW_CHANNELS = {
    MAP_VIEW_TOPIC: SceneUpdate,
    EGO_POSE_TOPIC: FrameTransform,
    BOXES_VIEW_TOPIC: SceneUpdate,
}
SENSOR_CHANNELS = {
    CAMERA_TOPIC: CompressedImage,
    LIDAR_TOPIC: PointCloud,
    CAMERA_CALIBRATION_TOPIC: CameraCalibration,
    SENSOR_TRANSFORMS_TOPIC: FrameTransform,
}
ALL_CHANNELS = {**DATA_CHANNELS, **VIEW_CHANNELS, **SENSOR_CHANNELS}
TICK_TOPICS = (EGO_TOPIC, TRACKS_TOPIC, TRAFFIC_LIGHTS_TOPIC)

# Frames of the Foxglove view: the global map frame and the ego rear axle.
MAP_FRAME = "map"
EGO_FRAME = "base_link"


def schema_name(message_class) -> str:
    return message_class.DESCRIPTOR.full_name
