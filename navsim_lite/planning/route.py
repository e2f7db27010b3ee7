"""Route correction, starting lane and centreline of PDM-Closed (pdm-score.md §4.2).

NAVSIM's ``route_utils.py`` repairs the logged route at iteration 0; we implement the parts our
maps need: the start roadblock (on-route good candidates first), a backward / forward BFS when the
ego starts off the route, BFS gap filling between unconnected route roadblocks, and the loop cut of
step 4 (the synthetic towns are small, so a 20 s log's route often passes the same junction twice).
"""

from __future__ import annotations

import heapq
from collections import deque
from dataclasses import dataclass

import numpy as np

from navsim_lite.geometry.polygons import distance_to_polygon, points_in_polygon
from navsim_lite.geometry.polylines import Path, polyline_headings
from navsim_lite.geometry.se2 import wrap_angle
from navsim_lite.scene.map import Lane, Map, MapLayer, Polygon
from navsim_lite.scene.vehicle import PACIFICA, VehicleParameters

CANDIDATE_RADIUS = 1.0  # m, roadblocks this close to the rear axle are start candidates
GOOD_LANE_DISTANCE = 3.0  # m, a candidate is "good" if a lane point is this close ...
GOOD_LANE_HEADING = np.pi / 4  # ... with a heading error below this
BACKWARD_DEPTH = 15
FORWARD_DEPTH = 30
FORWARD_TARGETS = 3  # the forward search may join any of the first 3 route roadblocks
CENTERLINE_WINDOW = 30  # Dijkstra targets the roadblock at start + 29
LOOP_OVERLAP_M2 = 1.0  # a connector overlapping an earlier one by more than this closes a loop
OVERLAP_GRID_M = 0.2  # sample spacing of the overlap-area estimate (no polygon clipping library)


@dataclass(frozen=True)
class Route:
    """The corrected route of one scene: roadblock ids in driving order and their lane ids."""

    roadblock_ids: tuple[str, ...]
    lane_ids: tuple[str, ...]


def _lane_heading_error(lane: Lane, pose: np.ndarray) -> tuple[float, float]:
    """Distance and absolute heading error of ``pose`` to the lane's nearest centreline point."""
    d = np.linalg.norm(lane.centerline - pose[:2], axis=1)
    i = int(d.argmin())
    heading = polyline_headings(lane.centerline)[i]
    return float(d[i]), float(abs(wrap_angle(heading - pose[2])))


def _start_roadblock(map_: Map, route_ids: tuple[str, ...], pose: np.ndarray) -> str:
    """The roadblock the ego starts in: on-route good candidates, then good ones, then the closest."""
    ids = list(map_.roadblocks)
    if not ids:
        raise ValueError(f"map {map_.name!r} has no roadblocks")
    # Exact distances only where the bounding box is within reach; the rest only need a lower bound.
    bounds = np.array([map_.roadblocks[i].polygon.bounds() for i in ids])
    gap = np.maximum(np.maximum(bounds[:, :2] - pose[:2], pose[:2] - bounds[:, 2:]), 0.0)
    distance = np.hypot(gap[:, 0], gap[:, 1])
    for k in np.flatnonzero(distance <= CANDIDATE_RADIUS):
        distance[k] = distance_to_polygon(pose[None, :2], map_.roadblocks[ids[k]].polygon)[0]
    if not (distance <= CANDIDATE_RADIUS).any():  # off every roadblock: the nearest needs exact distances
        distance = np.array([distance_to_polygon(pose[None, :2], map_.roadblocks[i].polygon)[0] for i in ids])
    near = [i for i, d in zip(ids, distance, strict=True) if d <= CANDIDATE_RADIUS]
    if not near:
        return ids[int(distance.argmin())]

    def good(rb_id: str) -> bool:
        for lane in map_.lanes_of_roadblocks([rb_id]):
            d, err = _lane_heading_error(lane, pose)
            if d < GOOD_LANE_DISTANCE and err < GOOD_LANE_HEADING:
                return True
        return False

    goods = [i for i in near if good(i)]
    on_route = [i for i in goods if i in route_ids]
    pick = on_route or goods or near
    return min(pick, key=lambda i: distance[ids.index(i)])


def _bfs(map_: Map, start: str, targets: set[str], depth: int, forward: bool) -> list[str] | None:
    """Shortest roadblock path from ``start`` to any of ``targets`` (both ends included) within ``depth``."""
    parents: dict[str, str | None] = {start: None}
    queue = deque([(start, 0)])
    while queue:
        node, level = queue.popleft()
        if node in targets and node != start:
            path = [node]
            while parents[path[-1]] is not None:
                path.append(parents[path[-1]])
            return path[::-1]
        if level >= depth:
            continue
        rb = map_.roadblocks[node]
        for nxt in rb.successors if forward else rb.predecessors:
            if nxt in map_.roadblocks and nxt not in parents:
                parents[nxt] = node
                queue.append((nxt, level + 1))
    return None


def correct_route(map_: Map, route_roadblock_ids: tuple[str, ...], ego_pose: np.ndarray) -> Route:
    """Repair the logged route so that it starts where the ego is and has no gaps."""
    route = [rb for rb in route_roadblock_ids if rb in map_.roadblocks]
    start = _start_roadblock(map_, tuple(route), np.asarray(ego_pose, dtype=np.float64))
    if not route:
        route = [start]
    if start not in route:
        back = _bfs(map_, route[0], {start}, BACKWARD_DEPTH, forward=False)
        if back is not None:  # start ... route[0], found walking backwards
            route = back[::-1][:-1] + route
        else:
            forward = _bfs(map_, start, set(route[:FORWARD_TARGETS]), FORWARD_DEPTH, forward=True)
            if forward is not None:
                route = forward[:-1] + route[route.index(forward[-1]) :]
            else:
                route = [start] + route
    filled = [route[0]]
    for nxt in route[1:]:
        prev = filled[-1]
        if nxt not in map_.roadblocks[prev].successors:
            gap = _bfs(map_, prev, {nxt}, FORWARD_DEPTH, forward=True)
            if gap is not None and len(gap) >= 3:
                filled.extend(gap[1:-1])
        filled.append(nxt)
    filled = cut_route_loop(map_, filled)
    lane_ids = tuple(lane.id for lane in map_.lanes_of_roadblocks(filled))
    return Route(tuple(filled), lane_ids)


def overlap_area(a: Polygon, b: Polygon, step: float = OVERLAP_GRID_M) -> float:
    """Area of the intersection of two polygons, counted on a ``step`` grid over their common bounds
    (exact to about one grid cell per metre of boundary: enough for a 1 m² threshold)."""
    lo = np.maximum(a.bounds()[:2], b.bounds()[:2])
    hi = np.minimum(a.bounds()[2:], b.bounds()[2:])
    if (hi <= lo).any():
        return 0.0
    xs = np.arange(lo[0] + step / 2, hi[0], step)
    ys = np.arange(lo[1] + step / 2, hi[1], step)
    grid = np.stack(np.meshgrid(xs, ys), axis=-1).reshape(-1, 2)
    inside = points_in_polygon(grid, a)
    inside[inside] = points_in_polygon(grid[inside], b)
    return float(inside.sum()) * step * step


def cut_route_loop(map_: Map, roadblock_ids: list[str]) -> list[str]:
    """The route up to (without) the first roadblock connector whose polygon overlaps an earlier
    connector of the route by more than ``LOOP_OVERLAP_M2`` (pdm-score.md §4.2 step 4), or the first
    roadblock already on the route, whichever comes first: the second pass through a junction or
    along a road. Without the cut the centreline passes the same place twice and the progress of a
    pose (its projection onto the centreline) can land on the second lap, hundreds of metres on.
    The repeated roadblock goes too: kept as the route's last entry, it would be the centreline's
    Dijkstra target and end the centreline in the start lane."""
    earlier: list[Polygon] = []
    for index, rb_id in enumerate(roadblock_ids):
        if rb_id in roadblock_ids[:index]:
            return roadblock_ids[:index]
        roadblock = map_.roadblocks[rb_id]
        if roadblock.layer != MapLayer.ROADBLOCK_CONNECTOR:
            continue
        if any(overlap_area(roadblock.polygon, seen) > LOOP_OVERLAP_M2 for seen in earlier):
            return roadblock_ids[:index]
        earlier.append(roadblock.polygon)
    return roadblock_ids


def starting_lane(
    map_: Map, route: Route, ego_pose: np.ndarray, vehicle: VehicleParameters = PACIFICA
) -> Lane:
    """On-route lane containing the rear axle with the smallest heading error; else one containing
    the ego centre; else the route lane closest to the ego."""
    pose = np.asarray(ego_pose, dtype=np.float64)
    lanes = [map_.lanes[i] for i in route.lane_ids]
    if not lanes:
        raise ValueError(f"map {map_.name!r}: the route has no lanes")
    containing = [lane for lane in lanes if points_in_polygon(pose[None, :2], lane.polygon)[0]]
    if containing:
        return min(containing, key=lambda lane: _lane_heading_error(lane, pose)[1])
    center = pose[:2] + vehicle.rear_axle_to_center * np.array([np.cos(pose[2]), np.sin(pose[2])])
    containing = [lane for lane in lanes if points_in_polygon(center[None], lane.polygon)[0]]
    if containing:
        return containing[0]
    return min(lanes, key=lambda lane: distance_to_polygon(center[None], lane.polygon)[0])


def _dijkstra_lanes(map_: Map, route: Route, start: Lane) -> list[Lane]:
    """Lane sequence from ``start`` to the route roadblock ``CENTERLINE_WINDOW - 1`` ahead (or the
    deepest, cheapest lane reached), over successors restricted to the route."""
    allowed = set(route.lane_ids)
    order = route.roadblock_ids
    start_index = order.index(start.roadblock_id) if start.roadblock_id in order else 0
    target_rb = order[min(start_index + CENTERLINE_WINDOW - 1, len(order) - 1)]
    best = {start.id: 1.0}
    depth = {start.id: 0}
    parent: dict[str, str | None] = {start.id: None}
    heap = [(1.0, start.id)]
    goal = None
    while heap:
        cost, lane_id = heapq.heappop(heap)
        if cost > best[lane_id]:
            continue
        if map_.lanes[lane_id].roadblock_id == target_rb:
            goal = lane_id
            break
        for nxt in map_.lanes[lane_id].successors:
            if nxt not in allowed:
                continue
            new_cost = cost + map_.lanes[nxt].length
            if new_cost < best.get(nxt, np.inf):
                best[nxt], parent[nxt], depth[nxt] = new_cost, lane_id, depth[lane_id] + 1
                heapq.heappush(heap, (new_cost, nxt))
    if goal is None:
        goal = min(best, key=lambda i: (-depth[i], best[i]))
    chain = [goal]
    while parent[chain[-1]] is not None:
        chain.append(parent[chain[-1]])
    return [map_.lanes[i] for i in reversed(chain)]


def centerline(map_: Map, route: Route, start: Lane) -> Path:
    """PDM-Closed's centreline: the concatenated centrelines of the Dijkstra lane sequence."""
    lanes = _dijkstra_lanes(map_, route, start)
    return Path.from_points(np.concatenate([lane.centerline for lane in lanes]))


def scene_route(scene) -> tuple[Route, Lane, Path]:
    """Corrected route, starting lane and centreline of a `Scene` at its current frame."""
    route = correct_route(scene.map, scene.route_roadblock_ids, scene.current_pose)
    lane = starting_lane(scene.map, route, scene.current_pose, scene.vehicle)
    return route, lane, centerline(scene.map, route, lane)


def speed_limit(lane: Lane, default: float = 15.0) -> float:
    """The starting lane's speed limit, or NAVSIM's 15 m/s when the map has none."""
    return float(lane.speed_limit) if lane.speed_limit else default
