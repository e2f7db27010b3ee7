"""Importer building blocks on small inputs built here: restricted unpickling, polygon queries,
roadblocks and intersections, motion and commands, the strict CommonRoad parser, the OpenScene fixture."""

from __future__ import annotations

import os
import pickle
import textwrap

import numpy as np
import pytest

from navsim_lite.errors import SceneLogError
from navsim_lite.geometry.boxes import corners_of_boxes, rectangles_overlap
from navsim_lite.geometry.polygons import PolygonSet, points_in_polygon
from navsim_lite.scene import DrivingCommand, Lane, Map, MapLayer, Polygon, TrackType, TrafficLightStatus
from navsim_lite.scenes.importers import commonroad, import_file
from navsim_lite.scenes.importers.checks import check_human
from navsim_lite.scenes.importers.convert import (
    DROP_NO_MAP,
    DROP_OFF_MAP,
    Route,
    driving_commands,
    motion_from_positions,
    route_of,
)
from navsim_lite.scenes.importers.mapping import MapIndex, group_roadblocks, infer_intersections, lane_polygon
from navsim_lite.scenes.importers.safe_pickle import load_pickle, loads
from tests.fixtures.openscene_fixture import FRAME_US, SPEED, ego_pose, write_openscene_log


class _Payload:
    def __init__(self, marker):
        self.marker = marker

    def __reduce__(self):
        return (os.system, (f"touch {self.marker}",))


def test_restricted_unpickler_loads_containers_and_arrays(tmp_path):
    data = {"a": np.arange(6, dtype=np.float32).reshape(2, 3), "b": [1, (2, 3)], "c": {"d": np.bool_(True)}}
    path = tmp_path / "ok.pkl"
    path.write_bytes(pickle.dumps(data, protocol=2))
    loaded = load_pickle(path)
    np.testing.assert_array_equal(loaded["a"], data["a"])
    assert loaded["b"] == [1, (2, 3)]


def test_restricted_unpickler_refuses_foreign_globals_without_running_them(tmp_path):
    marker = tmp_path / "pwned"
    path = tmp_path / "evil.pkl"
    path.write_bytes(pickle.dumps({"x": _Payload(marker)}))
    with pytest.raises(SceneLogError, match=r"evil\.pkl: pickle global: posix\.system is not allowed"):
        load_pickle(path)
    assert not marker.exists()
    with pytest.raises(SceneLogError, match="not a readable pickle"):
        loads(b"\x80\x04garbage", "bytes")


def test_points_in_polygon_respects_holes_and_polygon_set():
    square = Polygon(
        np.array([[0, 0], [10, 0], [10, 10], [0, 10]]), (np.array([[4, 4], [6, 4], [6, 6], [4, 6]]),)
    )
    inside = points_in_polygon(np.array([[1, 1], [5, 5], [11, 5]], float), square)
    assert inside.tolist() == [True, False, False]
    other = Polygon(np.array([[20, 0], [30, 0], [30, 10]]))
    assert PolygonSet([square, other]).contains(np.array([[25.0, 2.0], [1.0, 9.0]])).tolist() == [
        [False, True],
        [True, False],
    ]


def test_boxes_overlap_separating_axis():
    def box(x, y, heading, length, width):
        return corners_of_boxes(np.array([x, y, heading, length, width]))

    a = box(0.0, 0.0, 0.0, 4.0, 2.0)
    assert rectangles_overlap(a, box(3.9, 0.0, 0.0, 4.0, 2.0))
    assert not rectangles_overlap(a, box(4.1, 0.0, 0.0, 4.0, 2.0))
    assert not rectangles_overlap(a, box(3.0, 2.2, np.pi / 2, 1.0, 1.0))


def _straight_lane(lane_id, y_right, length=100.0, x0=0.0, **kwargs) -> Lane:
    xs = np.linspace(x0, x0 + length, 11)
    right = np.stack([xs, np.full_like(xs, y_right)], 1)
    left = right + [0.0, 3.5]
    return Lane(
        lane_id, MapLayer.LANE, "", (left + right) / 2, left, right, lane_polygon(left, right), **kwargs
    )


def test_adjacent_same_direction_lanes_form_one_roadblock():
    lanes = {
        "r": _straight_lane("r", 0.0, left_neighbor="l"),
        "l": _straight_lane("l", 3.5, right_neighbor="r"),
        "far": _straight_lane("far", 20.0),
    }
    roadblocks = {rb.id: rb for rb in group_roadblocks(lanes)}
    assert lanes["r"].roadblock_id == lanes["l"].roadblock_id != lanes["far"].roadblock_id
    shared = roadblocks[lanes["r"].roadblock_id]
    assert shared.lane_ids == ("r", "l")  # right to left
    points = np.array([[50.0, 1.0], [50.0, 6.0], [50.0, 8.0]])
    assert points_in_polygon(points, shared.polygon).tolist() == [True, True, False]


def _lane_between(lane_id, left, right, **kwargs) -> Lane:
    left, right = np.array(left, dtype=float), np.array(right, dtype=float)
    return Lane(
        lane_id, MapLayer.LANE, "", (left + right) / 2, left, right, lane_polygon(left, right), **kwargs
    )


def test_roadblock_polygon_is_its_lanes_union_where_the_joint_is_not_straight():
    """Two lanes whose joint edge kinks (corners (40, 0), (42, 3.5), (40, 7), as NGSIM Lankershim's
    lanelet ends do), continued by a roadblock that has one lane more on the right, starting at
    (44, -3.5). Closing each roadblock with a straight edge between its outer corners left a crack
    across the road at the joint that neither roadblock covered; every lane point is drivable now, and
    nothing outside the lanes became drivable."""
    lanes = {
        "r": _lane_between("r", [(0, 3.5), (42, 3.5)], [(0, 0), (40, 0)], left_neighbor="l"),
        "l": _lane_between("l", [(0, 7), (40, 7)], [(0, 3.5), (42, 3.5)], right_neighbor="r"),
        "p": _lane_between("p", [(40, 0), (100, 0)], [(44, -3.5), (100, -3.5)], left_neighbor="r2"),
        "r2": _lane_between(
            "r2", [(42, 3.5), (100, 3.5)], [(40, 0), (100, 0)], left_neighbor="l2", right_neighbor="p"
        ),
        "l2": _lane_between("l2", [(40, 7), (100, 7)], [(42, 3.5), (100, 3.5)], right_neighbor="r2"),
    }
    roadblocks = group_roadblocks(lanes)
    assert len(roadblocks) == 2
    drivable = PolygonSet([rb.polygon for rb in roadblocks])
    lane_union = PolygonSet([lane.polygon for lane in lanes.values()])
    crack = np.array([[40.8, 3.0], [40.5, 4.0]])  # in r and l, beyond both straight closing edges
    assert lane_union.contains_any(crack).all() and drivable.contains_any(crack).all()
    grid = np.stack(np.meshgrid(np.arange(-2, 102, 0.25), np.arange(-5, 9, 0.25)), -1).reshape(-1, 2)
    assert (drivable.contains_any(grid) == lane_union.contains_any(grid)).all()


def test_intersections_are_inferred_where_lanes_cross_not_where_they_are_adjacent():
    crossing = _straight_lane("x", 0.0)
    ys = np.linspace(-40, 40, 9)
    right = np.stack([np.full_like(ys, 52.0), ys], 1)
    left = right + [-3.5, 0.0]
    vertical = Lane("v", MapLayer.LANE, "", (left + right) / 2, left, right, lane_polygon(left, right))
    lanes = {"x": crossing, "v": vertical, "n": _straight_lane("n", 3.5, right_neighbor="x")}
    crossing.left_neighbor = "n"
    areas = infer_intersections(lanes)
    assert len(areas) == 1
    assert areas[0].layer == MapLayer.INTERSECTION
    assert points_in_polygon(np.array([[50.2, 1.7], [20.0, 1.7]]), areas[0].polygon).tolist() == [True, False]
    assert infer_intersections({"x": crossing, "n": lanes["n"]}) == []


def test_headings_recomputed_from_noisy_positions_and_glitches_ignored():
    rng = np.random.default_rng(0)
    t = np.arange(80) * 0.1
    xy = np.stack([8.0 * t, np.zeros_like(t)], 1) + rng.normal(0, 0.05, (80, 2))
    recorded = rng.normal(0, 0.3, 80)  # very noisy recorded headings around 0
    motion = motion_from_positions(xy, recorded, trust_heading=False)
    assert np.abs(motion.heading[5:-5]).max() < 0.05
    assert abs(np.median(np.linalg.norm(motion.velocity, axis=1)) - 8.0) < 0.1
    parked = np.zeros((60, 2))
    parked[30] = [-0.6, 0.0]  # a one-tick position glitch backwards
    heading = motion_from_positions(parked, np.zeros(60), trust_heading=False).heading
    assert np.abs(heading).max() < 1e-9


def test_route_drops_the_branch_of_a_fork_the_ego_left_for_its_sibling():
    """Lane a forks into b (bending right after x = 60) and c (straight); the two overlap where they
    start, so the match can say b for a while before the ego is clearly on c. The route is a, c (then
    c's extension): b kept would send the route, and PDM-Closed's, down the branch not taken."""
    xs = np.linspace(60, 100, 9)
    bend = np.stack([xs, -0.02 * (xs - 60) ** 2], 1)
    b = _lane_between("b", bend + [0, 3.5], bend, predecessors=("a",))
    lanes = {
        "a": _straight_lane("a", 0.0, length=60.0, successors=("b", "c")),
        "b": b,
        "c": _straight_lane("c", 0.0, length=40.0, x0=60.0, predecessors=("a",)),
    }
    map_ = Map.build("fork", lanes.values(), group_roadblocks(lanes))
    centres = np.array([[x, 1.75, 0.0] for x in (40.0, 55.0, 62.0, 70.0, 80.0)])
    route = route_of(MapIndex(map_), centres, ["a", "a", "b", "c", "c"])
    assert route.lane_ids == ("a", "c")
    assert route.roadblock_ids == (lanes["a"].roadblock_id, lanes["c"].roadblock_id)
    assert route_of(MapIndex(map_), centres, ["a", "a", "c", "c", "c"]).lane_ids == ("a", "c")


def _route(line: np.ndarray, driven_length: float = 1e9) -> Route:
    return Route(("lane",), ("rb",), line, driven_length)


def test_driving_command_follows_the_route():
    poses = np.array([[0.0, 0.0, 0.0]])
    straight = np.stack([np.linspace(0, 60, 61), np.zeros(61)], 1)
    arc = np.array([[20 * np.sin(a), 20 * (1 - np.cos(a))] for a in np.linspace(0, np.pi / 2, 40)])
    assert driving_commands(poses, _route(straight))[0] == DrivingCommand.STRAIGHT
    assert driving_commands(poses, _route(arc))[0] == DrivingCommand.LEFT
    assert driving_commands(poses, _route(arc * [1, -1]))[0] == DrivingCommand.RIGHT
    assert driving_commands(poses, _route(np.zeros((0, 2))))[0] == DrivingCommand.UNKNOWN
    # a turn only on the lane graph's extension beyond the ego's drive does not count
    late_turn = np.concatenate([straight[:11], arc + [10.0, 0.0]])
    assert driving_commands(poses, _route(late_turn, driven_length=2.0))[0] == DrivingCommand.STRAIGHT
    assert driving_commands(poses, _route(late_turn))[0] == DrivingCommand.LEFT


def _cr_xml(
    states: int = 70, step: str = "0.1", ego_x0: float = 5.0, position: bool = True, other=(60.0, 5.0, 40)
) -> str:
    def bound(y):
        return "".join(f"<point><x>{x}</x><y>{y}</y></point>" for x in (0, 50, 100, 150))

    def state(i, x0, v):
        pos = (
            f"<position><point><x>{x0 + v * i * 0.1:.3f}</x><y>1.75</y></point></position>"
            if position
            else ""
        )
        return f"{pos}<orientation><exact>0.0</exact></orientation><time><exact>{i}</exact></time>"

    def obstacle(oid, x0, v, n):
        traj = "".join(f"<state>{state(i, x0, v)}</state>" for i in range(1, n))
        return (
            f'<obstacle id="{oid}"><role>dynamic</role><type>car</type><shape><rectangle><length>4.5</length>'
            f"<width>1.8</width></rectangle></shape><initialState>{state(0, x0, v)}</initialState>"
            f"<trajectory>{traj}</trajectory></obstacle>"
        )

    return textwrap.dedent(
        f"""<?xml version="1.0" encoding="utf-8"?>
        <commonRoad benchmarkID="TEST_Road-1_1_T-1" commonRoadVersion="2018b" timeStepSize="{step}" source="test">
        <lanelet id="1"><leftBound>{bound(3.5)}</leftBound><rightBound>{bound(0.0)}</rightBound>
        <adjacentLeft ref="2" drivingDir="same"/></lanelet>
        <lanelet id="2"><leftBound>{bound(7.0)}</leftBound><rightBound>{bound(3.5)}</rightBound>
        <adjacentRight ref="1" drivingDir="same"/></lanelet>
        {obstacle(10, ego_x0, 10.0, states)}{obstacle(11, *other)}
        </commonRoad>"""
    )


def test_commonroad_each_long_enough_car_is_an_ego(tmp_path):
    path = tmp_path / "road.xml"
    path.write_text(_cr_xml(states=76))
    [item] = commonroad.import_file(path)  # car 11 has only 40 states: traffic only
    log = item.log
    assert log.name == "TEST_Road-1_1_T-1-ego10" and log.num_ticks == 76
    assert log.tracks.tokens.tolist() == ["cr-11"] and log.tracks.valid[:, 0].sum() == 40
    assert len(log.map.roadblocks) == 1  # the two adjacent lanelets
    assert log.vehicle.length == pytest.approx(4.5) and log.vehicle.width == pytest.approx(1.8)
    # rear axle behind the recorded box centre, speed from positions
    assert log.ego.x[0] == pytest.approx(5.0 - log.vehicle.rear_axle_to_center)
    assert np.allclose(log.ego.vx[5:-5], 10.0, atol=1e-6)
    # the ego drives 75 m from x=5: the map ends at x=150, so every token is kept
    assert item.tokens == log.tokens() and not item.dropped
    assert set(log.driving_command.tolist()) == {int(DrivingCommand.STRAIGHT)}


def test_commonroad_drops_tokens_whose_future_leaves_the_map(tmp_path):
    path = tmp_path / "road.xml"
    path.write_text(_cr_xml(states=96, ego_x0=80.0))  # drives from x=80 to x=175, the map ends at 150
    [item] = commonroad.import_file(path)
    assert item.dropped[DROP_OFF_MAP] == len(item.log.tokens()) - len(item.tokens) > 0
    assert item.tokens == item.log.tokens()[: len(item.tokens)]


@pytest.mark.parametrize(
    ("xml_kwargs", "message"),
    [
        ({"step": "0.2"}, r"timeStepSize: 0.2 s is not supported"),
        ({"position": False}, r"obstacle 10.state\[0\]: missing <position>"),
    ],
)
def test_commonroad_errors_name_file_and_field(tmp_path, xml_kwargs, message):
    path = tmp_path / "bad.xml"
    path.write_text(_cr_xml(**xml_kwargs))
    with pytest.raises(SceneLogError, match=rf"bad\.xml: {message}"):
        commonroad.import_file(path)


def test_commonroad_rejects_non_numeric_values(tmp_path):
    path = tmp_path / "bad.xml"
    path.write_text(_cr_xml().replace("<width>1.8</width>", "<width>wide</width>", 1))
    with pytest.raises(
        SceneLogError, match=r"obstacle 10.shape.rectangle.width: value 'wide' is not a number"
    ):
        commonroad.import_file(path)


def test_human_check_blames_driving_into_a_stopped_car(tmp_path):
    path = tmp_path / "road.xml"
    path.write_text(_cr_xml(states=76, other=(50.0, 0.0, 76)))  # a car stopped 45 m ahead of the ego
    [item] = commonroad.import_file(path, max_egos=1)  # the stopped car would be an ego too
    check = check_human(item.log, item.tokens, MapIndex(item.log.map))
    first = item.tokens[0]  # 1.5 s in: the ego reaches the stopped car 2.5 s later
    assert first in check.at_fault and check.contacts["stopped_track"] >= 1
    assert check.off_drivable == []
    last = item.tokens[-1]
    assert last in check.overlapping


def test_openscene_fixture_converts_to_a_10hz_log(tmp_path):
    path = write_openscene_log(tmp_path / "log.pkl", num_frames=14)
    [item] = import_file("openscene", path)
    log = item.log
    assert log.num_ticks == 66 and np.all(np.diff(log.timestamps_us) == 100_000)
    assert log.metadata.clock_origin_us == 0  # its timestamps are Unix times: the file keeps its own clock
    for frame in (0, 5, 13):  # ego poses hit the recorded frames exactly
        np.testing.assert_allclose(log.ego.poses[frame * 5], ego_pose(frame * FRAME_US * 1e-6), atol=1e-9)
    np.testing.assert_allclose(log.ego.vx, SPEED)
    lead = log.tracks.tokens.tolist().index("track-lead")
    np.testing.assert_allclose([log.tracks.x[0, lead], log.tracks.y[0, lead]], ego_pose(1.5)[:2], atol=1e-9)
    np.testing.assert_allclose(np.hypot(log.tracks.vx[0, lead], log.tracks.vy[0, lead]), SPEED)
    cone = log.tracks.tokens.tolist().index("track-cone")
    assert log.tracks.types[cone] == TrackType.TRAFFIC_CONE
    assert not log.tracks.valid[:35, cone].any() and log.tracks.valid[35:, cone].all()
    assert log.traffic_lights.status(0, "connector-1") == TrafficLightStatus.RED
    assert log.traffic_lights.status(40, "connector-1") == TrafficLightStatus.GREEN
    assert set(log.driving_command.tolist()) == {int(DrivingCommand.LEFT)}
    assert item.tokens == [] and item.dropped == {DROP_NO_MAP: 1}  # the pickle names a nuPlan map only


def test_openscene_rejects_bad_frames(tmp_path):
    path = tmp_path / "bad.pkl"
    frames = pickle.loads(write_openscene_log(tmp_path / "ok.pkl").read_bytes())
    del frames[3]["ego2global_rotation"]
    path.write_bytes(pickle.dumps(frames))
    with pytest.raises(SceneLogError, match=r"bad\.pkl: frame\[3\]: missing key 'ego2global_rotation'"):
        import_file("openscene", path)


def test_cli_imports_an_openscene_log_without_map_only_when_asked(tmp_path):
    from navsim_lite.cli import main
    from navsim_lite.io import SceneSet

    path = write_openscene_log(tmp_path / "log.pkl")
    plain, kept = tmp_path / "plain", tmp_path / "kept"
    assert main(["scenes", "import", "openscene", str(path), "--out", str(plain)]) == 0
    assert SceneSet(plain).logs() == [] and SceneSet(plain).tokens("imported") == []
    assert main(["scenes", "import", "openscene", str(path), "--out", str(kept), "--keep-uncovered"]) == 0
    scene_set = SceneSet(kept)
    assert scene_set.logs() == ["2021_10_06_17_43_07_veh-28_00508_00877"]
    assert scene_set.tokens("imported") == []


@pytest.mark.parametrize(
    ("original", "hostile", "message"),
    [
        (  # the map's far corner 10,000 km out: inside the world, but no scenario spans that much
            "<x>150</x><y>7.0</y>",
            "<x>1e7</x><y>7.0</y>",
            r"lanelet 2.leftBound.point\[3\].x: value 1e\+07 is 1e\+07 m from lanelet 1.leftBound.point\[0\].x "
            r"\(0\); a scenario's points must fit in a 10 km square",
        ),
        (
            "<x>5.000</x>",
            "<x>-1e10</x>",
            r"obstacle 10.state\[0\].position.x: value -1e\+10 lies outside the world \(\|x\| <= 1e\+07 m\)",
        ),
    ],
    ids=["map-spans-1e7", "obstacle-at-minus-1e10"],
)
def test_commonroad_refuses_points_outside_the_world(tmp_path, original, hostile, message):
    path = tmp_path / "far.xml"
    path.write_text(_cr_xml(states=76).replace(original, hostile, 1))
    with pytest.raises(SceneLogError, match=rf"far\.xml: {message}"):
        commonroad.import_file(path)


def _scenarionet_scenario(steps: int = 80) -> dict:
    """A ScenarioNet scenario: a straight two-lane road along x and the self-driving car at 10 m/s."""
    xs = np.linspace(0.0, 200.0, 21)

    def lane(y: float) -> dict:
        line = np.stack([xs, np.full_like(xs, y), np.zeros_like(xs)], axis=1)
        ring = np.concatenate([line[:, :2] + [0, 1.75], (line[:, :2] - [0, 1.75])[::-1]])
        return {"type": "LANE_SURFACE_STREET", "polyline": line, "polygon": ring}

    t = np.arange(steps) * 0.1
    state = {
        "position": np.stack([10.0 + 10.0 * t, np.zeros(steps), np.zeros(steps)], axis=1),
        "heading": np.zeros(steps),
        "velocity": np.stack([np.full(steps, 10.0), np.zeros(steps)], axis=1),
        "valid": np.ones(steps),
        "length": np.full(steps, 4.5),
        "width": np.full(steps, 1.8),
        "height": np.full(steps, 1.5),
    }
    return {
        "id": "scene-1",
        "length": steps,
        "metadata": {"sdc_id": "ego", "sample_rate": 0.1, "dataset": "test", "scenario_id": "scene-1"},
        "tracks": {"ego": {"type": "VEHICLE", "state": state}},
        "map_features": {"1": lane(0.0), "2": lane(3.5)},
    }


def test_scenarionet_scenario_built_here_imports(tmp_path):
    path = tmp_path / "scene.pkl"
    path.write_bytes(pickle.dumps(_scenarionet_scenario()))
    [item] = import_file("scenarionet", path)
    assert item.log.name == "test-scene-1" and item.log.num_ticks == 80 and item.tokens


@pytest.mark.parametrize(
    ("where", "value", "message"),
    [
        (
            ("map_features", "2", "polyline"),
            1e7,
            r"map_features\['2'\].polyline\[20\].x: value 1e\+07 is 1e\+07 m from "
            r"map_features\['1'\].polyline\[0\].x \(0\)",
        ),
        (
            ("tracks", "ego", "state", "position"),
            1e300,
            r"tracks\['ego'\].state.position\[20\].x: value 1e\+300 lies outside the world",
        ),
    ],
    ids=["map-spans-1e7", "ego-at-1e300"],
)
def test_scenarionet_refuses_points_outside_the_world(tmp_path, where, value, message):
    scenario = _scenarionet_scenario()
    *parents, key = where
    target = scenario
    for part in parents:
        target = target[part]
    target[key][20, 0] = value
    path = tmp_path / "far.pkl"
    path.write_bytes(pickle.dumps(scenario))
    with pytest.raises(SceneLogError, match=rf"far\.pkl: {message}"):
        import_file("scenarionet", path)
