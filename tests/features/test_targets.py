"""Target builders: the agent boxes' selection and order, and the BEV semantic map's pixel conventions
(row = metres ahead, column grows to the left), classes and painting order."""

from __future__ import annotations

import numpy as np

from navsim_lite.agents.ego_status_mlp.features import TrajectoryTarget as EgoStatusTrajectoryTarget
from navsim_lite.agents.perception.targets import (
    BEV_CLASSES,
    AgentBoxTargets,
    BevSemanticTarget,
    TrajectoryTarget,
    shared_target_builders,
)
from navsim_lite.scene import Map, MapArea, MapLayer, Polygon, TrackType
from tests.features.helpers import scene_objects
from tests.fixtures.roads import car, log_on_map, walkway_road_map

ROAD, WALKWAY, CENTRELINE, STATIC, VEHICLE, PEDESTRIAN = (BEV_CLASSES.index(c) for c in BEV_CLASSES[1:])


def scene_of(objects, map_=None, ego=(0.0, 0.0, 0.0)):
    log = log_on_map(map_ or walkway_road_map(), ego, 0.0, objects, name="targets-test")
    return log.scene(log.tokens()[0])


def bev_of(objects, map_=None, ego=(0.0, 0.0, 0.0)) -> np.ndarray:
    return BevSemanticTarget().compute_targets(scene_of(objects, map_, ego))["bev_semantic"]


def test_shapes_dtypes_and_names():
    targets = {}
    for builder in shared_target_builders():
        targets.update(builder.compute_targets(scene_of(scene_objects())))
    assert {k: (v.shape, v.dtype) for k, v in targets.items()} == {
        "trajectory": ((8, 3), np.float32),
        "agent_boxes": ((30, 5), np.float32),
        "agent_valid": ((30,), np.uint8),
        "bev_semantic": ((32, 64), np.uint8),
    }
    assert [b.name for b in shared_target_builders()] == ["trajectory_8x0.5s", "agent_boxes", "bev_semantic"]
    assert EgoStatusTrajectoryTarget is TrajectoryTarget  # ego_status_mlp keeps its builder and cache name


def test_vehicle_ahead_fills_row_ten_in_the_middle_columns():
    bev = bev_of([car("ahead", 10.0, 0.0)])  # 4.5 x 1.9 m: pixel centres x 8.5..11.5, y -0.5 and 0.5
    rows, columns = np.nonzero(bev == VEHICLE)
    assert sorted(set(rows)) == [8, 9, 10, 11] and sorted(set(columns)) == [31, 32]
    assert len(rows) == 8


def test_pedestrian_on_the_left_is_right_of_the_middle_column():
    bev = bev_of([("walker", TrackType.PEDESTRIAN, 5.0, 5.0, 0.0, 0.6, 0.6, 1.8)])
    rows, columns = np.nonzero(bev == PEDESTRIAN)
    assert rows.tolist() == [5] and columns.tolist() == [37]  # smaller than a pixel: its centre's pixel


def test_classes_and_painting_order():
    objects = [
        ("cone", TrackType.TRAFFIC_CONE, 20.0, -3.0, 0.0, 0.4, 0.4, 0.7),
        ("bike", TrackType.BICYCLE, 25.0, 1.0, 0.0, 1.8, 0.6, 1.5),
        ("behind", TrackType.VEHICLE, -10.0, 0.0, 0.0, 4.5, 1.9, 1.5),  # the backward half is not drawn
    ]
    bev = bev_of(objects)
    # straight road: lanes y in [-3.5, 3.5] with centrelines at y = -1.75 and 1.75, walkways beside them
    assert bev[3, 29] == ROAD and bev[3, 34] == ROAD
    assert bev[3, 30] == CENTRELINE and bev[3, 33] == CENTRELINE  # painted over the road
    assert bev[3, 36] == WALKWAY and bev[3, 38] == WALKWAY and bev[3, 27] == WALKWAY
    assert bev[3, 39] == 0 and bev[3, 20] == 0  # background beyond the walkways
    assert bev[20, 29] == STATIC
    assert bev[25, 33] == VEHICLE  # bicycles are vehicles, painted over the centreline
    assert (bev == VEHICLE).sum() == 1  # the vehicle behind the ego is not drawn


def test_turned_ego_sees_the_road_turned():
    bev = bev_of([], ego=(0.0, 0.0, np.pi / 2))  # facing the map's +y: the road runs across the rows
    assert (bev[0] == ROAD).all() and (bev[2] == ROAD).all()
    assert (bev[1] == CENTRELINE).all()  # the left lane's centreline, 1.75 m ahead
    assert (bev[4] == WALKWAY).all() and (bev[5] == WALKWAY).all()
    assert (bev[7:] == 0).all()  # beyond the walkway (y > 6.5 m in the map)


def test_polygon_holes_stay_out():
    square = np.array([[2.0, -5.0], [12.0, -5.0], [12.0, 5.0], [2.0, 5.0]])
    hole = np.array([[5.0, -2.0], [9.0, -2.0], [9.0, 2.0], [5.0, 2.0]])
    junction = MapArea("junction", MapLayer.INTERSECTION, Polygon(square, (hole,)))
    base = walkway_road_map(x0=100.0, x1=200.0)  # the road starts beyond the BEV
    map_ = Map.build("holes", base.lanes.values(), base.roadblocks.values(), [junction])
    bev = bev_of([], map_)
    road = bev == ROAD
    assert road[2:12, 27:37].sum() == 10 * 10 - 4 * 4  # centres x 2.5..11.5, y -4.5..4.5, minus the hole
    assert not road[5:9, 30:34].any() and road[2, 27] and road[11, 36]
    assert road.sum() == 10 * 10 - 4 * 4


def test_agent_boxes_nearest_vehicles_first():
    rng = np.random.default_rng(3)
    spots = rng.permutation(35)
    vehicles = [car(f"v{i}", 2.0 + 0.8 * k, -1.0 if i % 2 else 1.0, heading=0.3) for i, k in enumerate(spots)]
    others = [
        ("walker", TrackType.PEDESTRIAN, 1.0, 0.0, 0.0, 0.6, 0.6, 1.8),
        ("bike", TrackType.BICYCLE, 1.5, 0.0, 0.0, 1.8, 0.6, 1.5),
        car("far", 33.0, 0.0),  # outside the 32 m square
    ]
    targets = AgentBoxTargets().compute_targets(scene_of(vehicles + others, ego=(0.0, 0.0, 0.1)))
    boxes, valid = targets["agent_boxes"], targets["agent_valid"]
    assert valid.tolist() == [1] * 30
    distances = np.hypot(boxes[:, 0], boxes[:, 1])
    assert (np.diff(distances) >= 0).all()
    # the 30 nearest of the 35 vehicles (in the ego frame, turned by 0.1 rad); pedestrian and bicycle out
    expected = np.sort(
        np.hypot(*np.array([[0.8 * k + 2.0, -1.0 if i % 2 else 1.0] for i, k in enumerate(spots)]).T)
    )
    assert np.allclose(np.sort(distances), expected[:30], atol=1e-5)
    assert np.allclose(boxes[:, 2], 0.2, atol=1e-6)  # heading in the ego frame
    assert np.allclose(boxes[:, 3:], [4.5, 1.9])


def test_agent_boxes_pad_and_keep_the_square_edge():
    targets = AgentBoxTargets().compute_targets(scene_of([car("edge", 32.0, -32.0), car("out", 32.5, 0.0)]))
    assert targets["agent_valid"].tolist() == [1] + [0] * 29
    assert np.allclose(targets["agent_boxes"][0, :2], [32.0, -32.0])
    assert not targets["agent_boxes"][1:].any()
