import numpy as np
import pytest

from navsim_lite.planning.route import centerline, correct_route, scene_route, speed_limit, starting_lane
from tests.fixtures.roads import LANE_WIDTH, SEGMENT, SPEED_LIMIT, block_road_log, block_road_map


def test_route_starting_ahead_of_the_ego_is_extended_backwards():
    route = correct_route(block_road_map(), ("B1", "B2"), np.array([10.0, 0.0, 0.0]))
    assert route.roadblock_ids == ("B0", "B1", "B2")
    assert route.lane_ids == ("R0", "L0", "R1", "L1", "R2", "L2")


def test_route_gap_is_filled_and_unknown_ids_dropped():
    route = correct_route(block_road_map(), ("B0", "nowhere", "B2", "B3"), np.array([10.0, 0.0, 0.0]))
    assert route.roadblock_ids == ("B0", "B1", "B2", "B3")


def test_route_is_left_alone_when_the_ego_is_on_it_and_bridged_when_far_upstream():
    route = correct_route(block_road_map(), ("B0", "B1", "B2"), np.array([120.0, 0.0, 0.0]))
    assert route.roadblock_ids == ("B0", "B1", "B2")
    route = correct_route(block_road_map(), ("B3",), np.array([60.0, 0.0, 0.0]))
    assert route.roadblock_ids == ("B1", "B2", "B3")


def test_starting_lane_picks_the_lane_under_the_rear_axle():
    map_ = block_road_map()
    route = correct_route(map_, ("B0", "B1"), np.array([10.0, LANE_WIDTH, 0.0]))
    assert starting_lane(map_, route, np.array([10.0, LANE_WIDTH, 0.0])).id == "L0"
    assert starting_lane(map_, route, np.array([10.0, 0.2, 0.0])).id == "R0"
    # Off every lane: the closest route lane.
    assert starting_lane(map_, route, np.array([10.0, -3.0, 0.0])).id == "R0"


def test_centerline_follows_successors_to_the_end_of_the_route():
    map_ = block_road_map()
    route = correct_route(map_, ("B0", "B1", "B2", "B3"), np.array([10.0, 0.0, 0.0]))
    line = centerline(map_, route, map_.lanes["R0"])
    assert line.length == pytest.approx(4 * SEGMENT)
    np.testing.assert_allclose(line.poses[:, 1], 0.0)
    np.testing.assert_allclose(line.poses[:, 2], 0.0)
    # Duplicate lane-joint points are dropped, so arc length is strictly increasing.
    assert (np.diff(line.progress) > 0).all()


def test_scene_route_and_speed_limit():
    scene = block_road_log().scene("straight-000.0015")
    route, lane, line = scene_route(scene)
    assert lane.id == "R0" and route.roadblock_ids[0] == "B0"
    assert speed_limit(lane) == SPEED_LIMIT
    lane.speed_limit = None
    assert speed_limit(lane) == 15.0


def _loop_map(second_connector: tuple[float, float]):
    """Roadblocks A -> C1 -> B -> C2 -> D; C1 and C2 are 10 m square connectors, C2's corner at
    ``second_connector`` so that it overlaps C1 by a chosen area."""
    from navsim_lite.scene import Map, MapLayer, Polygon, Roadblock

    def square(x0, y0, size=10.0):
        return Polygon(np.array([[x0, y0], [x0 + size, y0], [x0 + size, y0 + size], [x0, y0 + size]]))

    chain = [
        ("A", MapLayer.ROADBLOCK, square(-10.0, 0.0)),
        ("C1", MapLayer.ROADBLOCK_CONNECTOR, square(0.0, 0.0)),
        ("B", MapLayer.ROADBLOCK, square(30.0, 0.0)),
        ("C2", MapLayer.ROADBLOCK_CONNECTOR, square(*second_connector)),
        ("D", MapLayer.ROADBLOCK, square(60.0, 0.0)),
    ]
    ids = [name for name, _, _ in chain]
    roadblocks = [
        Roadblock(
            id=name,
            layer=layer,
            lane_ids=(),
            polygon=polygon,
            successors=tuple(ids[k + 1 : k + 2]),
            predecessors=tuple(ids[max(k - 1, 0) : k]),
        )
        for k, (name, layer, polygon) in enumerate(chain)
    ]
    return Map.build("loop", [], roadblocks), tuple(ids)


def test_overlap_area_of_two_squares():
    from navsim_lite.planning.route import overlap_area

    map_, _ = _loop_map((5.0, 5.0))
    c1, c2 = map_.roadblocks["C1"].polygon, map_.roadblocks["C2"].polygon
    assert overlap_area(c1, c2) == pytest.approx(25.0, abs=0.5)
    assert overlap_area(c1, map_.roadblocks["B"].polygon) == 0.0


def test_route_is_cut_where_it_passes_a_junction_again():
    # C2 overlaps C1 by 25 m²: the route's second pass through the junction is dropped
    map_, ids = _loop_map((5.0, 5.0))
    route = correct_route(map_, ids, np.array([-5.0, 5.0, 0.0]))
    assert route.roadblock_ids == ("A", "C1", "B")
    # 0.5 m x 0.5 m of overlap is below the 1 m² threshold: no loop
    map_, ids = _loop_map((9.5, 9.5))
    assert correct_route(map_, ids, np.array([-5.0, 5.0, 0.0])).roadblock_ids == ids


def test_route_loop_cut_drops_the_repeated_start_roadblock():
    """A lap around the block repeats the start roadblock before its junction: the route ends before
    the repeat, so the centreline runs around the block instead of ending in the start lane."""
    from navsim_lite.planning.route import cut_route_loop

    map_, _ = _loop_map((9.5, 9.5))
    assert cut_route_loop(map_, ["A", "C1", "B", "C2", "A", "C1", "B"]) == ["A", "C1", "B", "C2"]
