"""Map construction shared by the importers: lane polygons from boundaries, roadblocks from adjacent
same-direction lanes (their polygon the union of their lanes), intersections inferred where lanes fork, merge or cross, and a `MapIndex` for
point queries (drivable area, which lane a pose is on)."""

from __future__ import annotations

from collections import defaultdict

import numpy as np

from navsim_lite.geometry.polygons import PolygonSet, convex_hull, points_in_polygon
from navsim_lite.geometry.polylines import resample_polyline, vertex_headings
from navsim_lite.geometry.se2 import wrap_angle
from navsim_lite.scene import DRIVABLE_LAYERS, Lane, Map, MapArea, MapLayer, Polygon, Roadblock

# Two lanes share a boundary when their facing boundaries' end points agree within this distance (m).
SHARED_BOUNDARY_TOLERANCE = 0.5
# A lane "is on" a pose when the pose lies in its polygon and their directions differ by less than this.
MAX_LANE_HEADING_ERROR = np.deg2rad(60.0)
INTERSECTION_SAMPLE_SPACING = 1.0  # m between the points that trace where two lanes overlap


def lane_polygon(left_boundary: np.ndarray, right_boundary: np.ndarray) -> Polygon:
    """Polygon of a lane: its left boundary forward, then its right boundary backward."""
    return Polygon(np.concatenate([left_boundary, right_boundary[::-1]]))


class _UnionFind:
    def __init__(self, items):
        self.parent = {item: item for item in items}

    def find(self, item):
        while self.parent[item] != item:
            self.parent[item] = self.parent[self.parent[item]]
            item = self.parent[item]
        return item

    def union(self, a, b):
        ra, rb = self.find(a), self.find(b)
        if ra != rb:
            self.parent[max(ra, rb)] = min(ra, rb)

    def groups(self) -> list[list]:
        out = defaultdict(list)
        for item in self.parent:
            out[self.find(item)].append(item)
        return [sorted(members) for _, members in sorted(out.items())]


def roadblock_polygon(ordered: list[Lane]) -> Polygon:
    """Polygon of side-by-side lanes ``ordered`` right to left: the leftmost lane's left boundary forward,
    the end edge through every lane's end point, the rightmost lane's right boundary backward, the start
    edge through every lane's start point.

    The ends pass through the lane corners between the outer two because the lanes of one roadblock
    need not end on a straight line (NGSIM Lankershim's lanelet joints kink across the road): closing
    with a straight edge from the outer corners cut a sliver off one roadblock that its successor,
    closed by its own straight edge between other outer corners (a lane more or less), did not cover,
    and the drivable union had a crack a few centimetres wide across the road at the joint (78 of the
    143 human DAC failures on real-ngsim, and 123 tokens the coverage check dropped)."""
    leftmost, rightmost = ordered[-1], ordered[0]
    end_corners = [lane.right_boundary[-1] for lane in reversed(ordered[1:])]  # left to right
    start_corners = [lane.left_boundary[0] for lane in ordered[:-1]]  # right to left
    return Polygon(
        np.concatenate(
            [
                leftmost.left_boundary,
                np.reshape(end_corners, (-1, 2)),
                rightmost.right_boundary[::-1],
                np.reshape(start_corners, (-1, 2)),
            ]
        )
    )


def _shares_boundary(right_lane: Lane, left_lane: Lane) -> bool:
    """True when ``left_lane`` lies directly left of ``right_lane`` along their whole length."""
    a, b = right_lane.left_boundary, left_lane.right_boundary
    return bool(
        np.linalg.norm(a[0] - b[0]) < SHARED_BOUNDARY_TOLERANCE
        and np.linalg.norm(a[-1] - b[-1]) < SHARED_BOUNDARY_TOLERANCE
    )


def group_roadblocks(lanes: dict[str, Lane]) -> list[Roadblock]:
    """Group lanes into roadblocks and set each lane's ``roadblock_id``.

    LANEs that are same-direction neighbours sharing their whole facing boundary form one ROADBLOCK,
    whose polygon is the union of its lanes (`roadblock_polygon`: the outer boundaries and every lane's
    end corners, so the union needs no polygon clipping). LANE_CONNECTORs are grouped by the roadblocks
    they connect into ROADBLOCK_CONNECTORs (their polygon is the hull of their lanes: the scorer never uses it).
    """
    plain = {lane_id: lane for lane_id, lane in lanes.items() if lane.layer == MapLayer.LANE}
    union = _UnionFind(plain)
    for lane in plain.values():
        left = plain.get(lane.left_neighbor) if lane.left_neighbor else None
        if left is not None and _shares_boundary(lane, left):
            union.union(lane.id, left.id)
    roadblocks: list[Roadblock] = []
    for members in union.groups():
        member_set = set(members)
        # Rightmost lane: its right neighbour is not in the group.
        rightmost = next(m for m in members if plain[m].right_neighbor not in member_set or len(members) == 1)
        ordered = [rightmost]
        while (
            plain[ordered[-1]].left_neighbor in member_set and plain[ordered[-1]].left_neighbor not in ordered
        ):
            ordered.append(plain[ordered[-1]].left_neighbor)
        if len(ordered) != len(members):  # neighbour links disagree: keep the lanes apart
            ordered = members
            polygons = [(m, plain[m].polygon) for m in members]
        else:
            polygons = [(ordered[0], roadblock_polygon([plain[m] for m in ordered]))]
        if len(polygons) > 1:
            for lane_id, polygon in polygons:
                roadblocks.append(Roadblock(f"rb_{lane_id}", MapLayer.ROADBLOCK, (lane_id,), polygon))
                plain[lane_id].roadblock_id = f"rb_{lane_id}"
            continue
        rb_id = f"rb_{ordered[0]}"
        for lane_id in ordered:
            plain[lane_id].roadblock_id = rb_id
        roadblocks.append(Roadblock(rb_id, MapLayer.ROADBLOCK, tuple(ordered), polygons[0][1]))

    connector_groups: dict[tuple[str, str], list[str]] = defaultdict(list)
    connectors = {lane_id: lane for lane_id, lane in lanes.items() if lane.layer == MapLayer.LANE_CONNECTOR}
    for lane in connectors.values():
        before = min((plain[p].roadblock_id for p in lane.predecessors if p in plain), default="")
        after = min((plain[s].roadblock_id for s in lane.successors if s in plain), default="")
        connector_groups[(before, after)].append(lane.id)
    for (before, after), members in sorted(connector_groups.items()):
        rb_id = f"rbc_{before or members[0]}_{after or members[0]}"
        if len(members) == 1:
            polygon = connectors[members[0]].polygon
        else:
            polygon = Polygon(convex_hull(np.concatenate([connectors[m].polygon.exterior for m in members])))
        for lane_id in members:
            connectors[lane_id].roadblock_id = rb_id
        roadblocks.append(Roadblock(rb_id, MapLayer.ROADBLOCK_CONNECTOR, tuple(sorted(members)), polygon))

    by_id = {rb.id: rb for rb in roadblocks}
    for rb in roadblocks:
        succ = {lanes[s].roadblock_id for m in rb.lane_ids for s in lanes[m].successors} - {rb.id}
        pred = {lanes[p].roadblock_id for m in rb.lane_ids for p in lanes[m].predecessors} - {rb.id}
        rb.successors = tuple(sorted(s for s in succ if s in by_id))
        rb.predecessors = tuple(sorted(p for p in pred if p in by_id))
    return roadblocks


def _trace_points(lane: Lane) -> np.ndarray:
    return np.concatenate(
        [
            resample_polyline(line, INTERSECTION_SAMPLE_SPACING)
            for line in (lane.centerline, lane.left_boundary, lane.right_boundary)
        ]
    )


def infer_intersections(
    lanes: dict[str, Lane], candidates: list[str] | None = None, whole_lanes: bool = False
) -> list[MapArea]:
    """INTERSECTION areas where lanes fork, merge or cross.

    Two lanes overlap when the centreline of one runs through the interior of the other and they are
    not each other's successor or neighbour: that is where branches of a fork or merge share road and
    where crossing lanes meet. Overlapping pairs whose traces touch are merged into one junction,
    whose polygon is the convex hull of the overlap (or, with ``whole_lanes``, of the whole lanes:
    nuScenes lane connectors lie entirely inside their junction, so there every candidate is a junction
    piece of its own, overlapping or not).
    """
    ids = sorted(candidates if candidates is not None else lanes)
    if not ids:
        return []
    polygons = PolygonSet([lanes[i].polygon for i in ids])
    # crosses[a, b]: the centreline of lane a runs inside lane b (its end points lie on shared edges).
    crosses = np.stack(
        [
            polygons.contains(resample_polyline(lanes[i].centerline, INTERSECTION_SAMPLE_SPACING)[1:-1]).any(
                axis=0
            )
            for i in ids
        ]
    )
    overlapping = np.triu(crosses | crosses.T, 1)
    pieces: list[np.ndarray] = [lanes[i].polygon.exterior for i in ids] if whole_lanes else []
    for a, b in zip(*np.nonzero(overlapping), strict=True):
        lane, other = lanes[ids[a]], lanes[ids[b]]
        if other.id in {*lane.successors, *lane.predecessors, lane.left_neighbor, lane.right_neighbor}:
            continue
        if whole_lanes:
            pieces.append(np.concatenate([lane.polygon.exterior, other.polygon.exterior]))
            continue
        trace_a, trace_b = _trace_points(lane), _trace_points(other)
        pieces.append(
            np.concatenate(
                [
                    trace_a[points_in_polygon(trace_a, other.polygon)],
                    trace_b[points_in_polygon(trace_b, lane.polygon)],
                ]
            )
        )
    pieces = [p for p in pieces if len(p) >= 3]
    if not pieces:
        return []
    union = _UnionFind(range(len(pieces)))
    lo = np.array([p.min(axis=0) for p in pieces])
    hi = np.array([p.max(axis=0) for p in pieces])
    touching = (lo[:, None, :] <= hi[None, :, :] + 1.0).all(-1) & (
        lo[None, :, :] <= hi[:, None, :] + 1.0
    ).all(-1)
    for i, j in zip(*np.nonzero(np.triu(touching, 1)), strict=True):
        union.union(int(i), int(j))
    areas = []
    for members in union.groups():
        ring = convex_hull(np.concatenate([pieces[m] for m in members]))
        if ring is not None:
            areas.append(MapArea(f"intersection_{len(areas)}", MapLayer.INTERSECTION, Polygon(ring)))
    return areas


class MapIndex:
    """Point queries on one `Map`, built once per map and shared by every log that uses it."""

    def __init__(self, map_: Map):
        self.map = map_
        self.lane_ids = sorted(map_.lanes)
        self.lanes = PolygonSet([map_.lanes[i].polygon for i in self.lane_ids])
        self.drivable = PolygonSet([poly for layer in DRIVABLE_LAYERS for _, poly in map_.polygons_of(layer)])
        self._samples = {i: resample_polyline(map_.lanes[i].centerline, 1.0) for i in self.lane_ids}
        self._headings = {
            i: vertex_headings(s) if len(s) > 1 else np.zeros(1) for i, s in self._samples.items()
        }

    def lane_heading_at(self, lane_id: str, point: np.ndarray) -> float:
        samples = self._samples[lane_id]
        k = int(np.argmin(np.linalg.norm(samples - point, axis=1)))
        return float(self._headings[lane_id][k])

    def match_lanes(self, poses: np.ndarray) -> list[str | None]:
        """The lane each pose ``(T, 3)`` is on (inside its polygon, heading within 60 degrees), or None.

        Where lanes overlap (forks, junctions) the previous tick's lane or one of its successors wins, so
        the match does not flicker between branches; otherwise the best-aligned lane."""
        inside = self.lanes.contains(poses[:, :2])
        matched: list[str | None] = []
        previous: str | None = None
        for t, pose in enumerate(poses):
            candidates = []
            for k in np.flatnonzero(inside[t]):
                lane_id = self.lane_ids[k]
                error = abs(float(wrap_angle(self.lane_heading_at(lane_id, pose[:2]) - pose[2])))
                if error < MAX_LANE_HEADING_ERROR:
                    candidates.append((error, lane_id))
            choice = None
            if candidates:
                ids = [c[1] for c in candidates]
                if previous in ids:
                    choice = previous
                else:
                    followers = [
                        c for c in candidates if previous and c[1] in self.map.lanes[previous].successors
                    ]
                    choice = min(followers or candidates)[1]
            matched.append(choice)
            previous = choice if choice is not None else previous
        return matched
