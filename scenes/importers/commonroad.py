"""CommonRoad scenarios (2018b and 2020a XML) of recorded traffic -> `Log`s, one per ego candidate.

A strict parser of our own on ``xml.etree`` rather than commonroad-io: the importer needs lanelets
and recorded trajectories only, the 2018b files (NGSIM) make commonroad-io warn on every obstacle,
and a parser of ours can name the file, element and value of every malformed field instead of a
library traceback, without adding a dependency with a heavy tree (shapely among it, which the project
rules out).

Every recorded car with at least `MIN_EGO_STATES` states (1.5 s of history + 5 s of future) becomes
the ego of one log in turn, its own trajectory the human log and every other obstacle its traffic.

The map is the lanelets as they are: no shoulder, median or kerb area is added, and the drivable area
is the union of the lanelets exactly (`mapping.roadblock_polygon`: a roadblock's ends pass through every
lane corner, so the kinked joints of the NGSIM lanelets leave no crack across the road). Where the
recorded box still leaves it, the lanelets and the traffic disagree: on real-ngsim every remaining human
DAC failure lies over an outer lanelet edge (kerb or median side, at most 0.48 m deep), most of them on
four lanelets that the whole recorded traffic drives off-centre (median lateral offset of the recorded
positions up to 0.52 m) or that are 0.4 m narrower than the median lanelet; 3.7 % of all moving recorded
cars' boxes on the map poke over an edge at any tick. A map registered to the traffic it scores would
hide that, so the edges stay where CommonRoad has them.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from navsim_lite.errors import SceneLogError
from navsim_lite.planning.forecasts import UNEXPLAINED_STOPS
from navsim_lite.scene import (
    FUTURE_TICKS,
    HISTORY_TICKS,
    TICK_US,
    BoundaryType,
    Lane,
    Log,
    LogMetadata,
    Map,
    MapLayer,
    Tracks,
    TrackType,
    TrafficLights,
)
from navsim_lite.scenes.importers.convert import (
    DT,
    ImportedLog,
    Motion,
    WorldExtent,
    covered_tokens,
    driving_commands,
    ego_states_from_rear_axle,
    motion_from_positions,
    route_of,
    safe_log_name,
    smooth_positions,
    unexplained_stops,
    vehicle_of_size,
)
from navsim_lite.scenes.importers.mapping import MapIndex, group_roadblocks, infer_intersections, lane_polygon

MIN_EGO_STATES = HISTORY_TICKS + FUTURE_TICKS + 1  # 66 states = 6.5 s at 10 Hz
DEFAULT_OBJECT_HEIGHT = 1.5  # m; CommonRoad boxes are 2-D
LICENCE = (
    "NGSIM data: US Federal Highway Administration (public data); CommonRoad conversion: TU Munich. "
    "Research and non-commercial benchmarking; keep this notice with derived files."
)

TRACK_TYPES = {
    "car": TrackType.VEHICLE,
    "truck": TrackType.VEHICLE,
    "bus": TrackType.VEHICLE,
    "motorcycle": TrackType.VEHICLE,
    "priorityVehicle": TrackType.VEHICLE,
    "parkedVehicle": TrackType.VEHICLE,
    "taxi": TrackType.VEHICLE,
    "train": TrackType.VEHICLE,
    "bicycle": TrackType.BICYCLE,
    "pedestrian": TrackType.PEDESTRIAN,
    "constructionZone": TrackType.CZONE_SIGN,
    "roadBoundary": TrackType.BARRIER,
    "building": TrackType.GENERIC_OBJECT,
    "pillar": TrackType.GENERIC_OBJECT,
    "median_strip": TrackType.BARRIER,
    "unknown": TrackType.GENERIC_OBJECT,
}
LINE_MARKINGS = {"dashed": BoundaryType.DASHED, "solid": BoundaryType.SOLID, "no_marking": BoundaryType.NONE}


@dataclass
class Obstacle:
    """One recorded object: contiguous integer time steps, box-centre positions, recorded headings."""

    id: str
    type: str
    length: float
    width: float
    steps: np.ndarray  # (S,) int
    xy: np.ndarray  # (S, 2)
    orientation: np.ndarray  # (S,)
    static: bool


@dataclass
class Scenario:
    benchmark_id: str
    version: str
    source: str
    lanes: dict[str, Lane]
    obstacles: list[Obstacle]


class _Reader:
    """Element accessors that raise `SceneLogError` naming the file, element and value; ``extent`` bounds
    the coordinates read."""

    def __init__(self, path: Path):
        self.source = str(path)
        self.extent = WorldExtent(self.source)

    def fail(self, where: str, problem: str):
        raise SceneLogError(self.source, where, problem)

    def child(self, element: ET.Element, tag: str, where: str) -> ET.Element:
        found = element.find(tag)
        if found is None:
            self.fail(where, f"missing <{tag}>")
        return found

    def number(self, element: ET.Element, where: str) -> float:
        """A value that is either bare text or wrapped in ``<exact>`` (both occur in CommonRoad files)."""
        exact = element.find("exact")
        if exact is None and element.find("intervalStart") is not None:
            self.fail(where, "is an interval; recorded states must be exact values")
        text = (exact if exact is not None else element).text
        try:
            value = float(text)
        except (TypeError, ValueError):
            self.fail(where, f"value {text!r} is not a number")
        if not np.isfinite(value):
            self.fail(where, f"value {text!r} is not finite")
        return value

    def point(self, element: ET.Element, where: str) -> tuple[float, float]:
        return (
            self.number(self.child(element, "x", where), f"{where}.x"),
            self.number(self.child(element, "y", where), f"{where}.y"),
        )

    def points(self, element: ET.Element, where: str) -> np.ndarray:
        pts = [self.point(p, f"{where}.point[{i}]") for i, p in enumerate(element.findall("point"))]
        if len(pts) < 2:
            self.fail(where, f"needs at least 2 points, has {len(pts)}")
        self.extent.add(f"{where}.point", pts)
        return np.array(pts)


def read_scenario(path: str | Path) -> Scenario:
    """Parse a CommonRoad XML file (2018b or 2020a) strictly."""
    path = Path(path)
    reader = _Reader(path)
    try:
        root = ET.parse(path).getroot()
    except (OSError, ET.ParseError) as error:
        reader.fail("file", f"not readable XML: {error}")
    if root.tag != "commonRoad":
        reader.fail("root element", f"is <{root.tag}>, expected <commonRoad>")
    version = root.get("commonRoadVersion", "")
    if version not in ("2018b", "2020a"):
        reader.fail("commonRoadVersion", f"{version!r} is not supported (2018b or 2020a)")
    step = root.get("timeStepSize")
    try:
        step_value = float(step)
    except (TypeError, ValueError):
        reader.fail("timeStepSize", f"{step!r} is not a number")
    if abs(step_value - DT) > 1e-9:
        reader.fail("timeStepSize", f"{step} s is not supported (logs are 10 Hz: 0.1 s)")
    lanes = _read_lanelets(reader, root)
    obstacles = _read_obstacles(reader, root, version)
    reader.extent.check()
    return Scenario(
        benchmark_id=root.get("benchmarkID") or path.stem,
        version=version,
        source=root.get("source", ""),
        lanes=lanes,
        obstacles=obstacles,
    )


def _read_lanelets(reader: _Reader, root: ET.Element) -> dict[str, Lane]:
    raw = {}
    for element in root.findall("lanelet"):
        lanelet_id = element.get("id")
        where = f"lanelet {lanelet_id}"
        if lanelet_id is None:
            reader.fail("lanelet", "has no id")
        if lanelet_id in raw:
            reader.fail(where, "duplicate lanelet id")
        left_el = reader.child(element, "leftBound", where)
        right_el = reader.child(element, "rightBound", where)
        left = reader.points(left_el, f"{where}.leftBound")
        right = reader.points(right_el, f"{where}.rightBound")
        if len(left) != len(right):
            reader.fail(
                where,
                f"leftBound has {len(left)} points, rightBound {len(right)} (CommonRoad needs equal counts)",
            )
        neighbours = {}
        for side in ("adjacentLeft", "adjacentRight"):
            adjacent = element.find(side)
            if adjacent is not None and adjacent.get("drivingDir") == "same":
                neighbours[side] = adjacent.get("ref")
        speed = element.find("speedLimit")
        raw[lanelet_id] = dict(
            left=left,
            right=right,
            successors=tuple(s.get("ref") for s in element.findall("successor")),
            predecessors=tuple(p.get("ref") for p in element.findall("predecessor")),
            left_neighbor=neighbours.get("adjacentLeft"),
            right_neighbor=neighbours.get("adjacentRight"),
            speed_limit=reader.number(speed, f"{where}.speedLimit") if speed is not None else None,
            left_type=_marking(reader, left_el, f"{where}.leftBound"),
            right_type=_marking(reader, right_el, f"{where}.rightBound"),
        )
    if not raw:
        reader.fail("lanelet", "the scenario has no lanelets (no map to score against)")
    reader.extent.check()  # before any lane polygon is built from the points
    for lanelet_id, fields in raw.items():
        for attr in ("successors", "predecessors"):
            for ref in fields[attr]:
                if ref not in raw:
                    reader.fail(
                        f"lanelet {lanelet_id}.{attr[:-1]}",
                        f"references lanelet {ref!r}, which is not defined",
                    )
        for attr in ("left_neighbor", "right_neighbor"):
            if fields[attr] is not None and fields[attr] not in raw:
                reader.fail(
                    f"lanelet {lanelet_id}.{attr}",
                    f"references lanelet {fields[attr]!r}, which is not defined",
                )
    return {
        lanelet_id: Lane(
            id=lanelet_id,
            layer=MapLayer.LANE,
            roadblock_id="",  # set by group_roadblocks
            centerline=(f["left"] + f["right"]) / 2.0,
            left_boundary=f["left"],
            right_boundary=f["right"],
            polygon=lane_polygon(f["left"], f["right"]),
            successors=f["successors"],
            predecessors=f["predecessors"],
            speed_limit=f["speed_limit"],
            left_neighbor=f["left_neighbor"],
            right_neighbor=f["right_neighbor"],
            left_boundary_type=f["left_type"],
            right_boundary_type=f["right_type"],
        )
        for lanelet_id, f in raw.items()
    }


def _marking(reader: _Reader, bound: ET.Element, where: str) -> BoundaryType:
    marking = bound.find("lineMarking")
    if marking is None:
        return BoundaryType.NONE
    text = (marking.text or "").strip()
    if text not in LINE_MARKINGS:
        reader.fail(f"{where}.lineMarking", f"{text!r} is not one of {sorted(LINE_MARKINGS)}")
    return LINE_MARKINGS[text]


def _read_obstacles(reader: _Reader, root: ET.Element, version: str) -> list[Obstacle]:
    elements = []
    if version == "2018b":
        for element in root.findall("obstacle"):
            role = (reader.child(element, "role", f"obstacle {element.get('id')}").text or "").strip()
            if role not in ("dynamic", "static"):
                reader.fail(f"obstacle {element.get('id')}.role", f"{role!r} is not 'dynamic' or 'static'")
            elements.append((element, role == "static", "type"))
    else:
        elements += [(e, False, "obstacleType") for e in root.findall("dynamicObstacle")]
        elements += [(e, True, "obstacleType") for e in root.findall("staticObstacle")]
    obstacles, seen = [], set()
    for element, static, type_tag in elements:
        obstacle = _read_obstacle(reader, element, static, type_tag)
        if obstacle.id in seen:
            reader.fail(f"obstacle {obstacle.id}", "duplicate obstacle id")
        seen.add(obstacle.id)
        obstacles.append(obstacle)
    return obstacles


def _read_obstacle(reader: _Reader, element: ET.Element, static: bool, type_tag: str) -> Obstacle:
    obstacle_id = element.get("id")
    where = f"obstacle {obstacle_id}"
    kind = (reader.child(element, type_tag, where).text or "").strip()
    if kind not in TRACK_TYPES:
        reader.fail(f"{where}.{type_tag}", f"{kind!r} is not a known obstacle type")
    length, width = _read_shape(reader, reader.child(element, "shape", where), f"{where}.shape")
    states = [reader.child(element, "initialState", where)]
    trajectory = element.find("trajectory")
    if trajectory is not None:
        states += trajectory.findall("state")
    steps, xy, orientation = [], [], []
    for i, state in enumerate(states):
        w = f"{where}.state[{i}]"
        step = reader.number(reader.child(state, "time", w), f"{w}.time")
        if step != int(step):
            reader.fail(f"{w}.time", f"{step} is not an integer time step")
        position = reader.child(state, "position", w)
        point = position.find("point")
        if point is None:
            reader.fail(f"{w}.position", "has no <point> (shapes as positions are not recorded states)")
        steps.append(int(step))
        xy.append(reader.point(point, f"{w}.position"))
        orientation.append(reader.number(reader.child(state, "orientation", w), f"{w}.orientation"))
    steps_arr = np.array(steps, dtype=np.int64)
    gaps = np.flatnonzero(np.diff(steps_arr) != 1)
    if len(gaps):
        g = int(gaps[0])
        reader.fail(f"{where}.trajectory", f"time steps are not consecutive: {steps[g]} then {steps[g + 1]}")
    reader.extent.add(f"{where}.state", xy, ".position")
    return Obstacle(obstacle_id, kind, length, width, steps_arr, np.array(xy), np.array(orientation), static)


def _read_shape(reader: _Reader, shape: ET.Element, where: str) -> tuple[float, float]:
    rectangle = shape.find("rectangle")
    if rectangle is not None:
        length = reader.number(reader.child(rectangle, "length", where), f"{where}.rectangle.length")
        width = reader.number(reader.child(rectangle, "width", where), f"{where}.rectangle.width")
    elif (circle := shape.find("circle")) is not None:
        length = width = 2.0 * reader.number(reader.child(circle, "radius", where), f"{where}.circle.radius")
    else:
        reader.fail(where, "only <rectangle> and <circle> shapes are supported")
    if length <= 0 or width <= 0:
        reader.fail(where, f"box {length} x {width} m is not positive")
    return length, width


def build_map(scenario: Scenario) -> Map:
    """Lanelets as lanes, roadblocks from adjacent same-direction lanelets, inferred intersections."""
    roadblocks = group_roadblocks(scenario.lanes)
    areas = infer_intersections(scenario.lanes)
    return Map.build(scenario.benchmark_id, scenario.lanes.values(), roadblocks, areas)


def ego_candidates(scenario: Scenario, min_states: int = MIN_EGO_STATES) -> list[Obstacle]:
    return [o for o in scenario.obstacles if o.type == "car" and not o.static and len(o.steps) >= min_states]


def import_file(path: str | Path, max_egos: int | None = None) -> list[ImportedLog]:
    """Every ego candidate of a CommonRoad file as one log (the first ``max_egos`` by obstacle order)."""
    path = Path(path)
    scenario = read_scenario(path)
    # Recorded (video-tracked) positions are smoothed once, here, so the ego, its traffic and every
    # quantity derived from them (motion, lane matching, coverage, stops) use the same path.
    scenario.obstacles = [
        o if o.static else replace(o, xy=smooth_positions(o.xy)) for o in scenario.obstacles
    ]
    map_ = build_map(scenario)
    map_.validate(str(path))
    index = MapIndex(map_)
    motions = {
        o.id: _static_motion(o)
        if o.static
        else motion_from_positions(o.xy, o.orientation, trust_heading=False)
        for o in scenario.obstacles
    }
    candidates = ego_candidates(scenario)
    if max_egos is not None:
        candidates = candidates[:max_egos]
    return [_ego_log(path, scenario, map_, index, motions, ego) for ego in candidates]


def _static_motion(obstacle: Obstacle) -> Motion:
    zeros = np.zeros((len(obstacle.steps), 2))
    return Motion(obstacle.orientation.copy(), zeros, zeros.copy(), np.zeros(len(obstacle.steps)))


def _ego_log(
    path: Path, scenario: Scenario, map_: Map, index: MapIndex, motions: dict, ego: Obstacle
) -> ImportedLog:
    steps = ego.steps
    vehicle = vehicle_of_size(ego.length, ego.width)
    motion = motions[ego.id]
    direction = np.stack([np.cos(motion.heading), np.sin(motion.heading)], axis=1)
    ego_states = ego_states_from_rear_axle(ego.xy - vehicle.rear_axle_to_center * direction, motion, vehicle)
    tracks = _tracks(scenario, motions, ego, steps)
    centres = np.concatenate([ego.xy, motion.heading[:, None]], axis=1)
    matched = index.match_lanes(centres)
    route = route_of(index, centres, matched)
    log = Log(
        name=safe_log_name(scenario.benchmark_id, f"ego{ego.id}"),
        timestamps_us=steps * TICK_US,
        map=map_,
        ego=ego_states,
        tracks=tracks,
        traffic_lights=TrafficLights.empty(len(steps)),
        route_roadblock_ids=route.roadblock_ids,
        driving_command=driving_commands(ego_states.poses, route),
        metadata=LogMetadata(
            source="commonroad",
            generator=f"CommonRoad {scenario.version}",
            licence=LICENCE,
            extra={
                "file": path.name,
                "benchmark_id": scenario.benchmark_id,
                "recording": scenario.source,
                "ego_obstacle_id": ego.id,
                # the box the scorer checks (`ScoringScene.vehicle`): the recorded car's, not the Pacifica
                "scored_ego_box": f"recorded {vehicle.length:.2f} x {vehicle.width:.2f} m (CommonRoad shape)",
                UNEXPLAINED_STOPS: unexplained_stops(ego_states, vehicle, tracks),
            },
        ),
        vehicle=vehicle,
    )
    log.validate(f"{path} ego {ego.id}")
    tokens, dropped = covered_tokens(log, index, matched)
    return ImportedLog(log, tokens, dropped)


def _tracks(scenario: Scenario, motions: dict, ego: Obstacle, steps: np.ndarray) -> Tracks:
    others = [o for o in scenario.obstacles if o.id != ego.id]
    t, n = len(steps), len(others)
    fields = {
        name: np.zeros((t, n)) for name in ("x", "y", "heading", "vx", "vy", "length", "width", "height")
    }
    valid = np.zeros((t, n), dtype=bool)
    for j, obstacle in enumerate(others):
        motion = motions[obstacle.id]
        if obstacle.static:
            rows, src = np.arange(t), np.zeros(t, dtype=np.int64)
        else:
            rows = np.flatnonzero((steps >= obstacle.steps[0]) & (steps <= obstacle.steps[-1]))
            src = steps[rows] - obstacle.steps[0]
        valid[rows, j] = True
        fields["x"][rows, j] = obstacle.xy[src, 0]
        fields["y"][rows, j] = obstacle.xy[src, 1]
        fields["heading"][rows, j] = motion.heading[src]
        fields["vx"][rows, j] = motion.velocity[src, 0]
        fields["vy"][rows, j] = motion.velocity[src, 1]
        fields["length"][rows, j] = obstacle.length
        fields["width"][rows, j] = obstacle.width
        fields["height"][rows, j] = DEFAULT_OBJECT_HEIGHT
    return Tracks(
        tokens=np.array([f"cr-{o.id}" for o in others], dtype=str),
        types=np.array([int(TRACK_TYPES[o.type]) for o in others], dtype=np.int8),
        valid=valid,
        **fields,
    )
