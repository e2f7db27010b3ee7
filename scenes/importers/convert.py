"""Conversion shared by the importers: motion from recorded positions (headings recomputed, velocities
and accelerations smoothed), ego states at the rear axle, the route and driving command from the lane
graph, and the map coverage check that drops tokens with a counted reason."""

from __future__ import annotations

import re
from collections import Counter
from dataclasses import dataclass, field

import numpy as np
from scipy.signal import savgol_filter

from navsim_lite.errors import SceneLogError
from navsim_lite.geometry.boxes import box_corners
from navsim_lite.geometry.polylines import drop_repeated_points, resample_polyline
from navsim_lite.geometry.se2 import rotate_vectors, wrap_angle
from navsim_lite.scene import (
    FUTURE_TICKS,
    DrivingCommand,
    EgoStates,
    Log,
    VehicleParameters,
)
from navsim_lite.scene import PACIFICA as _PACIFICA
from navsim_lite.scenes.importers.mapping import MapIndex

DT = 0.1  # s; every supported source records at 10 Hz
LOG_NAME_MAX = 120  # characters of a log name (it is also a file name)
VELOCITY_WINDOW = 7  # ticks (0.7 s) of the Savitzky-Golay fit behind velocities and headings
ACCELERATION_WINDOW = 11  # ticks; second derivatives need a longer fit to stay usable on NGSIM noise
MIN_HEADING_SPEED = 1.0  # m/s; below it a heading from positions is noise, so the last one is held
MAX_STEERING = 0.6  # rad; steering from yaw rate / speed blows up near standstill

COMMAND_LOOKAHEAD = 30.0  # m along the route (NAVSIM's command looks a few tens of metres ahead)
COMMAND_TURN_ANGLE = np.deg2rad(30.0)
COMMAND_MIN_LOOKAHEAD = 10.0  # m; a turn this close ahead shows as the route's heading change already
COMMAND_LATERAL_OFFSET = 3.0  # m: about one lane, so a lane change on the route counts as a turn
ROUTE_EXTENSION = 60.0  # m of lane graph appended after the last lane the log visits
COVERAGE_MARGIN = 0.5  # m on each side of the ego box that may lie off the map before a token is dropped
# The world a scenario lives in. Recorded scenarios span well under 1 km (NGSIM 0.2 km, nuScenes 0.7 km)
# and a whole city map about 10 km; the map index and the coverage checks cost time and memory in
# proportion to the span, so a stray 1e10 would ask for tens of GiB and 1e300 overflows.
WORLD_SIZE_M = 10_000.0  # a scenario's points fit in a square this wide
MAX_COORDINATE_M = 1e7  # and lie this close to the origin (UTM northings reach 1e7 m)


def safe_log_name(*ids: object) -> str:
    """A log name made of a source file's ids (benchmark, scenario, dataset, obstacle): every character
    other than a letter, digit, ``-`` or ``_`` becomes ``_``, so that the name is one file name inside the
    scene set (never ``..`` or a path) and one token prefix (no ``.``)."""
    name = re.sub(r"[^A-Za-z0-9_-]", "_", "-".join(str(part) for part in ids))[:LOG_NAME_MAX]
    return name or "log"


class WorldExtent:
    """The bounding box of a scenario's points as the reader meets them, with the field of each extreme
    point, so that a point outside the world is refused, naming the file, field and value, before a map
    or a track is built from it."""

    def __init__(self, source: str):
        self.source = source
        self.low: list[tuple[float, str] | None] = [None, None]  # per axis: (value, field)
        self.high: list[tuple[float, str] | None] = [None, None]

    def add(self, where: str, points: np.ndarray, suffix: str = "", valid: np.ndarray | None = None) -> None:
        """Points ``(N, 2)`` (only the ``valid`` rows where given); row ``i``'s x is the field
        ``{where}[{i}]{suffix}.x``."""
        points = np.asarray(points, dtype=np.float64).reshape(-1, 2)
        rows = np.arange(len(points)) if valid is None else np.flatnonzero(valid)
        if not len(rows):
            return
        for axis, name in enumerate("xy"):
            values = points[rows, axis]
            far = int(np.argmax(np.abs(values)))
            low, high = int(np.argmin(values)), int(np.argmax(values))
            if not abs(values[far]) <= MAX_COORDINATE_M:  # also NaN
                raise SceneLogError(
                    self.source,
                    f"{where}[{rows[far]}]{suffix}.{name}",
                    f"value {values[far]:g} lies outside the world (|{name}| <= {MAX_COORDINATE_M:g} m)",
                )
            if self.low[axis] is None or values[low] < self.low[axis][0]:
                self.low[axis] = (float(values[low]), f"{where}[{rows[low]}]{suffix}.{name}")
            if self.high[axis] is None or values[high] > self.high[axis][0]:
                self.high[axis] = (float(values[high]), f"{where}[{rows[high]}]{suffix}.{name}")

    def check(self) -> None:
        """Raise `SceneLogError` where the points seen so far span more than `WORLD_SIZE_M`."""
        for axis in range(2):
            if self.low[axis] is None:
                continue
            (low, low_field), (high, high_field) = self.low[axis], self.high[axis]
            if high - low > WORLD_SIZE_M:
                raise SceneLogError(
                    self.source,
                    high_field,
                    f"value {high:g} is {high - low:g} m from {low_field} ({low:g}); a scenario's points "
                    f"must fit in a {WORLD_SIZE_M / 1000:g} km square",
                )


# NGSIM positions come from video tracking and jitter by decimetres from frame to frame, which shows up
# as sub-second speed swings (comfort failures of the human) and boxes wobbling into neighbours. They
# are smoothed before anything is derived from them, with the symmetric exponential kernel that
# Thiemann, Treiber & Kesting use to reconstruct NGSIM trajectories ("Estimating acceleration and
# lane-changing dynamics from NGSIM trajectory data", Transportation Research Record 2088, 2008, eq. 1):
# zero-phase (no lag, so a braking car does not brake late). At the ends of a track the series is
# extended by point reflection (``scipy.signal.filtfilt``'s "odd" padding: constant velocity), so the
# ends are smoothed as much as the middle instead of keeping their raw jitter. Velocity, heading
# (direction of the smoothed velocity) and acceleration are all derivatives of the one smoothed path,
# so position, speed and heading agree.
POSITION_SMOOTHING_S = 0.5  # s: the kernel's decay width Delta (5 ticks); it spans +-3 Delta


def smooth_positions(xy: np.ndarray, width_s: float = POSITION_SMOOTHING_S) -> np.ndarray:
    """``(T, 2)`` positions smoothed by the symmetric exponential kernel ``w_d = exp(-|d| / Delta)``,
    ``Delta = width_s / DT``, ``|d| <= 3 Delta``, normalised, over the series padded by point reflection
    at both ends."""
    xy = np.asarray(xy, dtype=np.float64)
    delta = width_s / DT
    pad = min(int(round(3 * delta)), len(xy) - 1)
    if pad < 1:
        return xy.copy()
    head = 2 * xy[0] - xy[pad:0:-1]
    tail = 2 * xy[-1] - xy[-2 : -pad - 2 : -1]
    padded = np.concatenate([head, xy, tail])
    kernel = np.exp(-np.abs(np.arange(-pad, pad + 1)) / delta)
    kernel /= kernel.sum()
    return np.stack([np.convolve(padded[:, axis], kernel, mode="valid") for axis in range(2)], axis=1)


@dataclass
class Motion:
    """Smoothed motion of one track segment: ``(T,)`` heading and yaw rate, ``(T, 2)`` global velocity
    and acceleration."""

    heading: np.ndarray
    velocity: np.ndarray
    acceleration: np.ndarray
    yaw_rate: np.ndarray


def _fit_window(window: int, length: int) -> int:
    window = min(window, length if length % 2 else length - 1)
    return max(window, 0)


def _derivative(values: np.ndarray, window: int, order: int) -> np.ndarray:
    """``order``-th time derivative along axis 0 by a Savitzky-Golay fit (zeros if too short to fit)."""
    w = _fit_window(window, len(values))
    if w <= order + 1:
        return np.zeros_like(values) if order > 1 or len(values) < 2 else np.gradient(values, DT, axis=0)
    return savgol_filter(
        values, w, polyorder=min(2 + (order > 1), w - 1), deriv=order, delta=DT, axis=0, mode="interp"
    )


def motion_from_positions(xy: np.ndarray, recorded_heading: np.ndarray, trust_heading: bool) -> Motion:
    """Motion of one contiguous segment of ``(T, 2)`` positions at 10 Hz.

    Velocity and acceleration are smoothed derivatives of the positions. With ``trust_heading`` False
    (NGSIM: headings come from video tracking and jitter) the heading is the direction of travel
    wherever the speed exceeds `MIN_HEADING_SPEED` in the recorded direction, held through slower
    stretches, and the recorded one only when the object never moves that way.
    """
    velocity = _derivative(xy, VELOCITY_WINDOW, 1)
    acceleration = _derivative(xy, ACCELERATION_WINDOW, 2)
    if trust_heading:
        heading = wrap_angle(recorded_heading)
    else:
        speed = np.linalg.norm(velocity, axis=1)
        travel = np.arctan2(velocity[:, 1], velocity[:, 0])
        # A travel direction against the recorded orientation is a position glitch of a creeping car
        # (NGSIM has 3 m/s spikes on parked ones), not reversing: such ticks do not count as moving.
        agrees = np.abs(wrap_angle(travel - recorded_heading)) < np.pi / 2
        moving = (speed > MIN_HEADING_SPEED) & agrees
        if not moving.any():
            heading = wrap_angle(np.full(len(xy), _circular_mean(recorded_heading)))
        else:
            index = np.where(moving, np.arange(len(xy)), -1)
            index = np.maximum.accumulate(index)  # last moving tick so far
            index[index < 0] = np.flatnonzero(moving)[0]
            heading = travel[index]
    unwrapped = np.unwrap(heading)
    yaw_rate = _derivative(unwrapped, VELOCITY_WINDOW, 1)
    return Motion(
        heading=wrap_angle(heading), velocity=velocity, acceleration=acceleration, yaw_rate=yaw_rate
    )


def _circular_mean(angles: np.ndarray) -> float:
    return float(np.arctan2(np.sin(angles).mean(), np.cos(angles).mean()))


def vehicle_of_size(length: float, width: float, height: float = _PACIFICA.height) -> VehicleParameters:
    """Ego geometry for a recorded car of this box: the Pacifica's axle layout scaled to its length, so
    the scored ego box is exactly the recorded one."""
    scale = length / _PACIFICA.length
    return VehicleParameters(
        width=width,
        front_length=_PACIFICA.front_length * scale,
        rear_length=_PACIFICA.rear_length * scale,
        wheel_base=_PACIFICA.wheel_base * scale,
        cog_position_from_rear_axle=_PACIFICA.cog_position_from_rear_axle * scale,
        height=height,
    )


def ego_states_from_centre(
    xy: np.ndarray, recorded_heading: np.ndarray, vehicle: VehicleParameters, trust_heading: bool
) -> EgoStates:
    """Ego states at the rear axle from box-centre positions ``(T, 2)``."""
    motion = motion_from_positions(xy, recorded_heading, trust_heading)
    direction = np.stack([np.cos(motion.heading), np.sin(motion.heading)], axis=1)
    rear = xy - vehicle.rear_axle_to_center * direction
    return ego_states_from_rear_axle(rear, motion, vehicle)


def ego_states_from_rear_axle(rear_xy: np.ndarray, motion: Motion, vehicle: VehicleParameters) -> EgoStates:
    """Ego states from rear-axle positions and the motion (heading, yaw rate) of the vehicle."""
    velocity = _derivative(rear_xy, VELOCITY_WINDOW, 1)
    acceleration = _derivative(rear_xy, ACCELERATION_WINDOW, 2)
    v_ego = rotate_vectors(velocity, -motion.heading)
    a_ego = rotate_vectors(acceleration, -motion.heading)
    speed = np.maximum(np.abs(v_ego[:, 0]), MIN_HEADING_SPEED)
    steering = np.clip(np.arctan(vehicle.wheel_base * motion.yaw_rate / speed), -MAX_STEERING, MAX_STEERING)
    return EgoStates(
        x=rear_xy[:, 0],
        y=rear_xy[:, 1],
        heading=motion.heading,
        vx=v_ego[:, 0],
        vy=v_ego[:, 1],
        ax=a_ego[:, 0],
        ay=a_ego[:, 1],
        yaw_rate=motion.yaw_rate,
        steering=steering,
    )


def ego_centres(log: Log) -> np.ndarray:
    """``(T, 3)`` box-centre poses of the ego."""
    poses = log.ego.poses.copy()
    poses[:, 0] += log.vehicle.rear_axle_to_center * np.cos(poses[:, 2])
    poses[:, 1] += log.vehicle.rear_axle_to_center * np.sin(poses[:, 2])
    return poses


@dataclass
class Route:
    """The lanes a log's ego drives on, as roadblocks, and the centreline through them."""

    lane_ids: tuple[str, ...]
    roadblock_ids: tuple[str, ...]
    centerline: np.ndarray  # (M, 2); empty when the ego is on no lane
    driven_length: float  # metres of the centreline the ego drives within the log; the rest is extension


def route_of(index: MapIndex, centres: np.ndarray, matched: list[str | None]) -> Route:
    """The route of an ego: the lanes it is on in order (less a fork's branch it left for the
    sibling branch, `_is_sibling_branch`), extended along the lane graph by `ROUTE_EXTENSION` metres
    (the best-aligned successor at each step). The centreline follows the
    ego's positions snapped to its lanes' centrelines, then the extension lanes' centrelines."""
    lanes = index.map.lanes
    lane_ids: list[str] = []
    snapped = []
    for pose, lane_id in zip(centres, matched, strict=True):
        if lane_id is None:
            continue
        if not lane_ids or lane_ids[-1] != lane_id:
            if _is_sibling_branch(lanes, lane_ids, lane_id):
                lane_ids.pop()
            lane_ids.append(lane_id)
        snapped.append(_closest_point(lanes[lane_id].centerline, pose[:2]))
    if not lane_ids:
        return Route((), (), np.zeros((0, 2)), 0.0)
    extension = []
    last = lanes[lane_ids[-1]]
    tail = _polyline_after(last.centerline, snapped[-1])
    added = float(np.linalg.norm(np.diff(tail, axis=0), axis=1).sum()) if len(tail) > 1 else 0.0
    extension.append(tail)
    seen = set(lane_ids)
    while added < ROUTE_EXTENSION and last.successors:
        end_heading = np.arctan2(*(last.centerline[-1] - last.centerline[-2])[::-1])
        options = [index.map.lanes[s] for s in last.successors if s not in seen]
        if not options:
            break
        last = min(
            options,
            key=lambda lane: (
                abs(
                    float(
                        wrap_angle(np.arctan2(*(lane.centerline[1] - lane.centerline[0])[::-1]) - end_heading)
                    )
                ),
                lane.id,
            ),
        )
        lane_ids.append(last.id)
        seen.add(last.id)
        extension.append(last.centerline)
        added += last.length
    driven = drop_repeated_points(np.array(snapped), tolerance=0.05)
    driven_length = float(np.linalg.norm(np.diff(driven, axis=0), axis=1).sum())
    centerline = drop_repeated_points(np.concatenate([driven, *extension]), tolerance=0.05)
    roadblocks = []
    for lane_id in lane_ids:
        rb = index.map.lanes[lane_id].roadblock_id
        if not roadblocks or roadblocks[-1] != rb:
            roadblocks.append(rb)
    return Route(tuple(lane_ids), tuple(dict.fromkeys(roadblocks)), centerline, driven_length)


def _is_sibling_branch(lanes: dict, lane_ids: list[str], next_id: str) -> bool:
    """Whether the last lane of ``lane_ids`` is a branch the ego only seemed to be on: ``next_id``
    follows the lane before it, not it. Where a lane forks, the branches overlap for metres and the
    match can pick the one the ego then leaves (nuScenes scene-0103: a turn connector, then the
    straight one); kept, it sends the route, and PDM-Closed's route correction with it, down the
    branch not taken, and the ego's own drive then counts as against traffic (DDC)."""
    if len(lane_ids) < 2:
        return False
    before, last = lanes[lane_ids[-2]], lanes[lane_ids[-1]]
    return (
        next_id not in last.successors and next_id in before.successors and lane_ids[-1] in before.successors
    )


def _project(line: np.ndarray, point: np.ndarray) -> tuple[int, np.ndarray]:
    """Segment index and closest point of ``point``'s projection onto a polyline."""
    a, b = line[:-1], line[1:]
    ab = b - a
    t = np.clip(((point - a) * ab).sum(1) / np.maximum((ab * ab).sum(1), 1e-12), 0.0, 1.0)
    candidates = a + t[:, None] * ab
    segment = int(np.argmin(np.linalg.norm(candidates - point, axis=1)))
    return segment, candidates[segment]


def _closest_point(line: np.ndarray, point: np.ndarray) -> np.ndarray:
    return _project(line, point)[1]


def _polyline_after(line: np.ndarray, point: np.ndarray) -> np.ndarray:
    """The vertices of ``line`` strictly ahead of ``point``'s projection onto it (so that appending
    them after ``point`` never steps backwards)."""
    return line[_project(line, point)[0] + 1 :]


def driving_commands(poses: np.ndarray, route: Route) -> np.ndarray:
    """NAVSIM-style command per tick ``(T,)`` int8 from the route (not the speed profile): LEFT or RIGHT
    when the route `COMMAND_LOOKAHEAD` metres ahead of the ego's place on it has turned by more than 30
    degrees or moved more than a lane to the side, else STRAIGHT; UNKNOWN without a route.

    The look-ahead stops where the ego's drive in the log ends (but reaches at least
    `COMMAND_MIN_LOOKAHEAD`): beyond it the route is the lane graph's guess, and a slow ego in front of
    a T-junction would otherwise get a turn it never takes."""
    route_centerline = route.centerline
    commands = np.full(len(poses), int(DrivingCommand.UNKNOWN), dtype=np.int8)
    if len(route_centerline) < 2:
        return commands
    dense = resample_polyline(route_centerline, 0.5)
    s = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(dense, axis=0), axis=1))])
    heading = np.arctan2(np.gradient(dense[:, 1]), np.gradient(dense[:, 0]))
    for t, (x, y, _) in enumerate(poses):
        k = int(np.argmin(np.hypot(dense[:, 0] - x, dense[:, 1] - y)))
        target = max(min(s[k] + COMMAND_LOOKAHEAD, route.driven_length), s[k] + COMMAND_MIN_LOOKAHEAD)
        j = min(int(np.searchsorted(s, target)), len(dense) - 1)
        # Measured in the route's own frame at the ego, so a car angled in its lane (or halfway through
        # a lane change already) does not see a turn in a straight road.
        turn = float(wrap_angle(heading[j] - heading[k]))
        dx, dy = dense[j] - dense[k]
        lateral = float(-np.sin(heading[k]) * dx + np.cos(heading[k]) * dy)
        if turn > COMMAND_TURN_ANGLE or (
            abs(turn) <= COMMAND_TURN_ANGLE and lateral > COMMAND_LATERAL_OFFSET
        ):
            commands[t] = DrivingCommand.LEFT
        elif turn < -COMMAND_TURN_ANGLE or lateral < -COMMAND_LATERAL_OFFSET:
            commands[t] = DrivingCommand.RIGHT
        else:
            commands[t] = DrivingCommand.STRAIGHT
    return commands


# Stops of the human that the recording does not explain. Neither NGSIM (CommonRoad 2018b) nor nuScenes
# records traffic-light states, so where the human waits at a red light or a stop sign the reference
# planner sees an empty road and drives on, and EP scores the human against a drive it could not make.
# A stop with no recorded object just ahead of the ego is such a wait: the importer lists it in the log
# metadata (``extra["unexplained_stops"]``) and PDM-Closed stops at it as at a red light's stop line
# (`navsim_lite.planning.forecasts.recorded_stop_boxes`). A stop behind a recorded car is left alone:
# the reference sees that car and queues behind it itself.
STOP_SPEED = 0.3  # m/s; below it the recorded ego counts as standing
MIN_STOP_TICKS = 10  # 1 s: shorter dips below STOP_SPEED are creeping in a queue, not a wait
LEAD_GAP = 8.0  # m from the ego's front bumper: an object this close ahead explains the stop
LEAD_LATERAL_MARGIN = 0.5  # m beyond the two half widths, for an object to count as ahead in the lane
STOP_LINE_DEPTH = 0.5  # m; the stop box is a thin line across the lane, as a red light's is
STOP_LINE_CLEARANCE = 0.5  # m between the front bumper at rest and the line (so the ego never touches it)
# m across, centred on the human: a signal stops the whole approach, and PDM-Closed drives the route lane's
# centreline, which can lie a lane beside the recorded car (nuScenes scene-0757: 2.4 m), so a line only
# as wide as the car would miss it
STOP_LINE_WIDTH = 7.0


def unexplained_stops(ego_states: EgoStates, vehicle: VehicleParameters, tracks) -> list[dict]:
    """The human's stops (standing for at least `MIN_STOP_TICKS`) during which, for at least
    `MIN_STOP_TICKS` ticks, no recorded object is within `LEAD_GAP` ahead of its front bumper (waiting
    at a line after the car ahead has left counts; queueing behind a car that stays does not):
    ``[{"start_tick", "end_tick", "box": [x, y, heading, length, width]}]`` (ticks of the log, end
    exclusive; the box a stop line `STOP_LINE_CLEARANCE` ahead of the front bumper where the human
    stands last, so creeping up to the line does not touch it, `STOP_LINE_WIDTH` across)."""
    standing = np.abs(ego_states.vx) < STOP_SPEED
    edges = np.flatnonzero(np.diff(np.concatenate([[0], standing.astype(np.int8), [0]])))
    poses = ego_states.poses
    front = vehicle.front_length  # rear axle -> front bumper
    stops = []
    for start, end in zip(edges[0::2], edges[1::2], strict=True):
        if end - start < MIN_STOP_TICKS:
            continue
        unexplained = sum(
            not _lead_within(tracks, tick, poses[tick, :2], poses[tick, 2], front, vehicle.half_width)
            for tick in range(start, end)
        )
        if unexplained < MIN_STOP_TICKS:
            continue
        x, y, heading = poses[end - 1]
        ahead = front + STOP_LINE_CLEARANCE + STOP_LINE_DEPTH / 2
        box = [
            float(x + ahead * np.cos(heading)),
            float(y + ahead * np.sin(heading)),
            float(heading),
            STOP_LINE_DEPTH,
            STOP_LINE_WIDTH,
        ]
        stops.append({"start_tick": int(start), "end_tick": int(end), "box": box})
    return stops


def _lead_within(tracks, tick: int, rear_axle: np.ndarray, heading: float, front: float, half_width: float):
    """Whether a recorded object's box centre lies ahead of the ego at ``tick`` with its near end within
    `LEAD_GAP` of the front bumper and laterally inside the ego's corridor."""
    valid = tracks.valid[tick]
    if not valid.any():
        return False
    offset = np.stack([tracks.x[tick, valid] - rear_axle[0], tracks.y[tick, valid] - rear_axle[1]], axis=1)
    along, across = rotate_vectors(offset, -heading).T
    half_extent = np.maximum(tracks.length[tick, valid], tracks.width[tick, valid]) / 2
    ahead = (along > front) & (along - half_extent - front < LEAD_GAP)
    beside = np.abs(across) < half_width + tracks.width[tick, valid] / 2 + LEAD_LATERAL_MARGIN
    return bool((ahead & beside).any())


# Reasons a token is dropped (counted in `ImportedLog.dropped`).
DROP_OFF_MAP = "ego future leaves the map"
DROP_NO_LANE = "ego on no lane at the current frame"
DROP_NO_MAP = "no map"


@dataclass
class ImportedLog:
    """A converted log, the tokens that survived the map coverage check, and why the others did not."""

    log: Log
    tokens: list[str]
    dropped: Counter = field(default_factory=Counter)


def covered_tokens(log: Log, index: MapIndex, matched: list[str | None]) -> tuple[list[str], Counter]:
    """Tokens whose map covers the ego from the current frame through the whole future window, and
    whose current pose is on a lane (the reference planner needs one).

    "Covers" means the ego box shrunk by `COVERAGE_MARGIN` on every side stays on the drivable area:
    a recorded car whose box pokes out by more than that is driving where the map has no road
    (a turn pocket or driveway the map lacks, a misaligned map), and scoring it there would score
    the map, not the driver. Smaller excursions stay in the split and count against the human.
    """
    if len(index.drivable) == 0:
        return [], Counter({DROP_NO_MAP: len(log.token_ticks())})
    centres = ego_centres(log)
    core = box_corners(
        centres[:, :2],
        centres[:, 2],
        max(log.vehicle.length - 2 * COVERAGE_MARGIN, 0.0) / 2,
        max(log.vehicle.width - 2 * COVERAGE_MARGIN, 0.0) / 2,
    )  # (T, 4, 2)
    points = np.concatenate([centres[:, None, :2], core], axis=1)  # (T, 5, 2)
    on_map = index.drivable.contains_any(points.reshape(-1, 2)).reshape(len(centres), -1).all(axis=1)
    kept, dropped = [], Counter()
    for tick, token in zip(log.token_ticks(), log.tokens(), strict=True):
        if not on_map[tick : tick + FUTURE_TICKS + 1].all():
            dropped[DROP_OFF_MAP] += 1
        elif matched[tick] is None:
            dropped[DROP_NO_LANE] += 1
        else:
            kept.append(token)
    return kept, dropped
