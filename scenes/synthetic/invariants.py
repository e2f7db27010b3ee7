"""Checks that every generated log must pass before it ships: the human never overlaps a box, all
four corners of its box stay inside the drivable polygons (ROADBLOCK, INTERSECTION, CARPARK_AREA),
its comfort stays inside NAVSIM's bounds, and signals are never green for two conflicting movements."""

from __future__ import annotations

import numpy as np
from scipy.signal import savgol_filter

from navsim_lite.geometry.boxes import convex_overlap, corners_of_boxes, ego_coords
from navsim_lite.geometry.polygons import PolygonIndex
from navsim_lite.scene import DRIVABLE_LAYERS, Log, TrafficLightStatus, VehicleParameters

# NAVSIM / nuPlan comfort bounds (pdm-score.md §3.7), tightened by a margin so that the human passes
# after LQR re-simulation too
COMFORT_MARGIN = 0.9
MAX_LON_ACCEL, MIN_LON_ACCEL = 2.40, -4.05
MAX_LAT_ACCEL = 4.89
MAX_JERK = 8.37
MAX_LON_JERK = 4.13
MAX_YAW_RATE = 0.95
MAX_YAW_ACCEL = 1.93
COMFORT_WINDOW = 41  # NAVSIM v1.1 scores 4 s at 10 Hz


def ego_corners(x: np.ndarray, y: np.ndarray, heading: np.ndarray, vehicle: VehicleParameters) -> np.ndarray:
    """``(T, 4, 2)`` corners of the ego box from rear-axle poses."""
    return ego_coords(np.stack([x, y, heading], axis=-1), vehicle)[..., :4, :]


def inside_any(points: np.ndarray, polygons) -> np.ndarray:
    """``(P,)`` True where a point lies strictly inside one of the polygons (the scorer's DAC test)."""
    polygons = list(polygons)
    if not polygons:
        return np.zeros(len(points), dtype=bool)
    return PolygonIndex(polygons).contains(points).any(axis=0)


def comfort_violations(ax: np.ndarray, ay: np.ndarray, heading: np.ndarray, dt: float = 0.1) -> list[str]:
    """NAVSIM v1.1's six comfort checks over windows ``(..., n)`` of samples (Savitzky-Golay
    derivatives along the last axis); one message per failed check, naming its worst value."""
    n = ax.shape[-1]
    m = COMFORT_MARGIN
    ax_s = savgol_filter(ax, n if n % 2 else n - 1, 2, axis=-1)
    ay_s = savgol_filter(ay, n if n % 2 else n - 1, 2, axis=-1)
    jerk = savgol_filter(
        savgol_filter(np.hypot(ax, ay), 8, 2, axis=-1), min(41, n), 2, deriv=1, delta=dt, axis=-1
    )
    lon_jerk = savgol_filter(savgol_filter(ax, 8, 2, axis=-1), min(41, n), 2, deriv=1, delta=dt, axis=-1)
    unwrapped = np.unwrap(heading, axis=-1)
    yaw_rate = savgol_filter(unwrapped, 5, 2, deriv=1, delta=dt, axis=-1)
    yaw_accel = savgol_filter(unwrapped, 5, 3, deriv=2, delta=dt, axis=-1)
    checks = (
        ("lon accel", ax_s, MIN_LON_ACCEL * m, MAX_LON_ACCEL * m),
        ("lat accel", ay_s, -MAX_LAT_ACCEL * m, MAX_LAT_ACCEL * m),
        ("jerk", jerk, -MAX_JERK * m, MAX_JERK * m),
        ("lon jerk", lon_jerk, -MAX_LON_JERK * m, MAX_LON_JERK * m),
        ("yaw rate", yaw_rate, -MAX_YAW_RATE * m, MAX_YAW_RATE * m),
        ("yaw accel", yaw_accel, -MAX_YAW_ACCEL * m, MAX_YAW_ACCEL * m),
    )
    return [
        f"{name} {float(v.flat[np.argmax(np.abs(v))]):.2f} outside ({lo:.2f}, {hi:.2f})"
        for name, v, lo, hi in checks
        if not ((v > lo) & (v < hi)).all()
    ]


def conflicting_light_pairs(log: Log) -> list[tuple[str, str]]:
    """Signal ids of pairs of signalised lane connectors whose paths cross or merge, coming from
    different lanes."""
    connectors = [lane for lane in log.map.lanes.values() if lane.traffic_light_id is not None]
    pairs = []
    for i, a in enumerate(connectors):
        for b in connectors[i + 1 :]:
            if set(a.predecessors) & set(b.predecessors):
                continue
            merge = bool(set(a.successors) & set(b.successors))
            if merge or _polylines_cross(a.centerline, b.centerline):
                pairs.append((a.traffic_light_id, b.traffic_light_id))
    return pairs


def _polylines_cross(p: np.ndarray, q: np.ndarray) -> bool:
    a, b = p[:-1, None], p[1:, None]
    c, d = q[None, :-1], q[None, 1:]

    def orient(u, v, w):
        return np.sign(
            (v[..., 0] - u[..., 0]) * (w[..., 1] - u[..., 1])
            - (v[..., 1] - u[..., 1]) * (w[..., 0] - u[..., 0])
        )

    return bool(((orient(a, b, c) * orient(a, b, d) < 0) & (orient(c, d, a) * orient(c, d, b) < 0)).any())


def check_log(log: Log) -> list[str]:
    """Every invariant violation of a generated log, as readable strings (empty: the log may ship)."""
    problems = []
    ego, vehicle = log.ego, log.vehicle
    corners = ego_corners(ego.x, ego.y, ego.heading, vehicle)  # (T, 4, 2)
    drivable = [p for layer in DRIVABLE_LAYERS for _, p in log.map.polygons_of(layer)]
    inside = inside_any(corners.reshape(-1, 2), drivable).reshape(-1, 4)
    if not inside.all():
        t = int(np.flatnonzero(~inside.all(axis=1))[0])
        problems.append(f"ego corner off the drivable area at tick {t}")
    tracks = log.tracks
    if tracks.num_objects:
        boxes = np.stack([tracks.x, tracks.y, tracks.heading, tracks.length, tracks.width], axis=-1)
        overlap = convex_overlap(corners[:, None], corners_of_boxes(boxes)) & tracks.valid
        if overlap.any():
            t, j = np.argwhere(overlap)[0]
            problems.append(f"ego overlaps track {tracks.tokens[j]} at tick {int(t)}")
    # every 4 s window that a token's plan can be scored on
    windows = np.arange(0, log.num_ticks - COMFORT_WINDOW + 1, 5)[:, None] + np.arange(COMFORT_WINDOW)
    for problem in comfort_violations(ego.ax[windows], ego.ay[windows], ego.heading[windows]):
        problems.append(f"comfort: {problem}")
    lights = log.traffic_lights
    index = {light_id: j for j, light_id in enumerate(lights.ids.tolist())}
    green = lights.states == int(TrafficLightStatus.GREEN)
    for a, b in conflicting_light_pairs(log):
        both = green[:, index[a]] & green[:, index[b]]
        if both.any():
            problems.append(f"signals {a} and {b} both green at tick {int(np.flatnonzero(both)[0])}")
    return problems
