"""Polyline projection and distance with GEOS semantics (shapely ``LineString.project`` / ``distance``)."""

from __future__ import annotations

import numpy as np
from numba import njit

from navsim_lite.geometry.scene_runs import scene_runs


class Polyline:
    """A 2-D polyline ``(C, 2)`` with per-segment data precomputed for batched queries."""

    def __init__(self, points):
        self.points = np.asarray(points, dtype=np.float64)[:, :2]
        self.start = self.points[:-1]
        self.delta = self.points[1:] - self.points[:-1]
        self.length2 = self.delta[:, 0] * self.delta[:, 0] + self.delta[:, 1] * self.delta[:, 1]
        self.lengths = np.sqrt(self.length2)
        self.start_measure = np.concatenate([[0.0], np.cumsum(self.lengths)[:-1]])

    def _segment_terms(self, points: np.ndarray):
        px = points[:, 0, None] - self.start[None, :, 0]
        py = points[:, 1, None] - self.start[None, :, 1]
        with np.errstate(divide="ignore", invalid="ignore"):
            ratio = (px * self.delta[None, :, 0] + py * self.delta[None, :, 1]) / self.length2[None]
        return px, py, ratio

    def distance_to_segments(self, points: np.ndarray) -> np.ndarray:
        """``(M, S)`` distances of points ``(M, 2)`` to each segment (GEOS ``pointToSegment``)."""
        px, py, ratio = self._segment_terms(points)
        to_start = np.sqrt(px * px + py * py)
        ex = points[:, 0, None] - self.points[None, 1:, 0]
        ey = points[:, 1, None] - self.points[None, 1:, 1]
        to_end = np.sqrt(ex * ex + ey * ey)
        with np.errstate(divide="ignore", invalid="ignore"):
            side = ((-py) * self.delta[None, :, 0] - (-px) * self.delta[None, :, 1]) / self.length2[None]
            interior = np.abs(side) * np.sqrt(self.length2)[None]
        distance = np.where(ratio <= 0.0, to_start, np.where(ratio >= 1.0, to_end, interior))
        return np.where(self.length2[None] == 0.0, to_start, distance)

    def project(self, points: np.ndarray) -> np.ndarray:
        """Arc length ``(M,)`` of the nearest point (first nearest segment wins), clamped to the polyline."""
        points = np.asarray(points, dtype=np.float64).reshape(-1, 2)
        distance = self.distance_to_segments(points)
        _, _, ratio = self._segment_terms(points)
        at_start = (points[:, 0, None] == self.start[None, :, 0]) & (
            points[:, 1, None] == self.start[None, :, 1]
        )
        at_end = (points[:, 0, None] == self.points[None, 1:, 0]) & (
            points[:, 1, None] == self.points[None, 1:, 1]
        )
        ratio = np.where(at_start, 0.0, np.where(at_end, 1.0, ratio))
        measure = np.where(
            ratio <= 0.0,
            self.start_measure[None],
            np.where(ratio <= 1.0, self.start_measure[None] + ratio * self.lengths[None], np.nan),
        )
        # ratio > 1 or NaN (zero-length segment): the segment's end measure.
        measure = np.where(np.isnan(measure), self.start_measure[None] + self.lengths[None], measure)
        nearest = np.argmin(distance, axis=1)
        return measure[np.arange(len(points)), nearest]

    def distance(self, points: np.ndarray) -> np.ndarray:
        """Euclidean distance ``(M,)`` of points to the polyline."""
        points = np.asarray(points, dtype=np.float64).reshape(-1, 2)
        return self.distance_to_segments(points).min(axis=1)


@njit(cache=True, error_model="numpy")
def _segment_distance_and_measure(x, y, sx, sy, endx, endy, dx, dy, length2, length, start_measure):
    """GEOS ``pointToSegment`` distance and ``segmentNearestMeasure`` of point (x, y) on one segment (a
    zero-length segment's ratio is NaN: numpy's division semantics)."""
    px, py = x - sx, y - sy
    ex, ey = x - endx, y - endy
    ratio = (px * dx + py * dy) / length2
    side = ((-py) * dx - (-px) * dy) / length2
    to_start = np.sqrt(px * px + py * py)
    if length2 == 0.0 or ratio <= 0.0:
        distance = to_start
    elif ratio >= 1.0:
        distance = np.sqrt(ex * ex + ey * ey)
    else:
        distance = np.abs(side) * np.sqrt(length2)
    if x == sx and y == sy:
        ratio = 0.0
    elif x == endx and y == endy:
        ratio = 1.0
    if ratio <= 0.0:
        measure = start_measure
    elif ratio <= 1.0:
        measure = start_measure + ratio * length
    else:  # beyond the end, or NaN
        measure = start_measure + length
    return distance, measure


CHUNK_SEGMENTS = 8


class PackedPolylines:
    """Several polylines (one per group) padded to one segment count, for batched projection and distance
    with each point measured against its own group's polyline (GEOS semantics as `Polyline`).

    Segments are grouped in chunks of `CHUNK_SEGMENTS` with a bounding circle each. A point's distance to
    the polyline is at most min over chunks of (distance to the centre + radius), and a chunk whose
    (distance - radius) exceeds that cannot hold the nearest point, so only the segments of the remaining
    chunks are measured exactly (the first nearest segment still wins ties)."""

    def __init__(self, polylines: list):
        lines = [Polyline(p) for p in polylines]
        chunks = max(-(-len(line.start) // CHUNK_SEGMENTS) for line in lines)
        segments = chunks * CHUNK_SEGMENTS
        groups = len(lines)
        self.start = np.full((groups, segments, 2), np.inf)
        self.end = np.full((groups, segments, 2), np.inf)
        self.delta = np.zeros((groups, segments, 2))
        self.length2 = np.zeros((groups, segments))
        self.lengths = np.zeros((groups, segments))
        self.start_measure = np.zeros((groups, segments))
        self.chunk_centre = np.full((groups, chunks, 2), np.inf)
        self.chunk_radius = np.zeros((groups, chunks))
        for g, line in enumerate(lines):
            n = len(line.start)
            self.start[g, :n], self.end[g, :n], self.delta[g, :n] = line.start, line.points[1:], line.delta
            self.length2[g, :n], self.lengths[g, :n] = line.length2, line.lengths
            self.start_measure[g, :n] = line.start_measure
            if n == 0:
                continue
            # all chunks at once: per chunk, the centre of the box of its segments' ends and the farthest end
            first = np.arange(0, n, CHUNK_SEGMENTS)
            ends = line.points[1:]
            low = np.minimum.reduceat(np.minimum(line.start, ends), first, axis=0)
            high = np.maximum.reduceat(np.maximum(line.start, ends), first, axis=0)
            centre = (low + high) / 2.0
            owner = np.repeat(centre, np.diff(np.append(first, n)), axis=0)  # each segment's chunk centre
            reach = np.maximum(np.hypot(*(line.start - owner).T), np.hypot(*(ends - owner).T))
            self.chunk_centre[g, : len(first)] = centre
            # a little slack so that rounding never drops the chunk of the nearest point
            self.chunk_radius[g, : len(first)] = np.maximum.reduceat(reach, first) * (1 + 1e-12) + 1e-9

    def arrays(self) -> dict[str, np.ndarray]:
        """The segment and chunk arrays by name, for storing."""
        return dict(vars(self))

    @classmethod
    def from_arrays(cls, arrays: dict[str, np.ndarray]) -> PackedPolylines:
        out = cls.__new__(cls)
        out.__dict__.update(arrays)
        return out

    def _nearest(self, points: np.ndarray, group: np.ndarray):
        """Per point ``(R, M)``: distance to, and measure along, the first nearest segment of its polyline."""
        owner = np.repeat(np.asarray(group, dtype=np.int64), points.shape[1])
        distance, measure = _nearest_segments(
            np.ascontiguousarray(points.reshape(-1, 2)), owner, self.chunk_centre, self.chunk_radius,
            self.start, self.end, self.delta, self.length2, self.lengths, self.start_measure,
        )  # fmt: skip
        return distance.reshape(points.shape[:-1]), measure.reshape(points.shape[:-1])

    def project(self, points: np.ndarray, group: np.ndarray) -> np.ndarray:
        """``(R, M)`` arc length of the nearest point on polyline ``group[r]`` (first nearest segment wins)."""
        return self._nearest(np.asarray(points, dtype=np.float64), np.asarray(group))[1]

    def distance(self, points: np.ndarray, group: np.ndarray) -> np.ndarray:
        """``(R, M)`` Euclidean distance of points ``(R, M, 2)`` to polyline ``group[r]``."""
        return self._nearest(np.asarray(points, dtype=np.float64), np.asarray(group))[0]


class SceneByScenePolylines:
    """Single-group `PackedPolylines` of several scenes (one centreline each), queried like one pack of all
    of them: each query runs scene by scene on that scene's rows. Joining them instead would copy every
    scene's segment arrays, padded to the longest, and make every point visit the padding's chunks."""

    def __init__(self, packs: list[PackedPolylines]):
        self.packs = packs

    def _by_scene(self, query: str, points: np.ndarray, group: np.ndarray) -> np.ndarray:
        points = np.asarray(points, dtype=np.float64)
        out = np.empty(points.shape[:-1])
        for g, rows in scene_runs(group):
            mine = points[rows]
            out[rows] = getattr(self.packs[g], query)(mine, np.zeros(len(mine), dtype=np.int64))
        return out

    def project(self, points: np.ndarray, group: np.ndarray) -> np.ndarray:
        """`PackedPolylines.project`."""
        return self._by_scene("project", points, group)

    def distance(self, points: np.ndarray, group: np.ndarray) -> np.ndarray:
        """`PackedPolylines.distance`."""
        return self._by_scene("distance", points, group)


@njit(cache=True)
def _nearest_segments(points, owner, chunk_centre, chunk_radius, start, end, delta, length2, lengths,
                      start_measure):  # fmt: skip
    """Distance ``(Q,)`` to, and measure along, the first nearest segment of polyline ``owner[q]`` for each
    point ``(Q, 2)``, measuring exactly only the segments of chunks whose circle may hold the nearest point
    (inf and 0 for a point without a finite segment)."""
    num_chunks = chunk_centre.shape[1]
    distance = np.full(len(points), np.inf)
    measure = np.zeros(len(points))
    to_centre = np.empty(num_chunks)
    for q in range(len(points)):
        g = owner[q]
        x, y = points[q, 0], points[q, 1]
        bound = np.inf
        for c in range(num_chunks):
            to_centre[c] = np.hypot(x - chunk_centre[g, c, 0], y - chunk_centre[g, c, 1])
            bound = min(bound, to_centre[c] + chunk_radius[g, c])
        best, best_measure = np.inf, 0.0
        for c in range(num_chunks):
            if not to_centre[c] - chunk_radius[g, c] <= bound:
                continue
            for s in range(c * CHUNK_SEGMENTS, (c + 1) * CHUNK_SEGMENTS):
                if not np.isfinite(start[g, s, 0]):
                    continue
                d, m = _segment_distance_and_measure(
                    x, y, start[g, s, 0], start[g, s, 1], end[g, s, 0], end[g, s, 1], delta[g, s, 0],
                    delta[g, s, 1], length2[g, s], lengths[g, s], start_measure[g, s],
                )  # fmt: skip
                if d < best:  # the first nearest segment wins ties
                    best, best_measure = d, m
        distance[q], measure[q] = best, best_measure
    return distance, measure


class Path:
    """A path of poses ``(K, 3)`` with cumulative arc length: NAVSIM's ``PDMPath``.

    Consecutive duplicate points are dropped (lane ends repeat the next lane's start), headings
    are unwrapped so that linear interpolation never turns the long way round.
    """

    def __init__(self, poses: np.ndarray):
        poses = np.asarray(poses, dtype=np.float64).reshape(-1, 3)
        keep = np.ones(len(poses), dtype=bool)
        keep[1:] = np.linalg.norm(np.diff(poses[:, :2], axis=0), axis=1) > 1e-6
        poses = poses[keep].copy()
        if len(poses) < 2:
            raise ValueError(f"a path needs at least 2 distinct points, got {len(poses)}")
        poses[:, 2] = np.unwrap(poses[:, 2])
        self.poses = poses
        self.progress = np.concatenate(
            [[0.0], np.cumsum(np.linalg.norm(np.diff(poses[:, :2], axis=0), axis=1))]
        )

    @classmethod
    def from_points(cls, points: np.ndarray) -> Path:
        """A path through ``(K, 2)`` points, headings from the segment directions."""
        points = np.asarray(points, dtype=np.float64).reshape(-1, 2)
        keep = np.ones(len(points), dtype=bool)
        keep[1:] = np.linalg.norm(np.diff(points, axis=0), axis=1) > 1e-6
        points = points[keep]
        return cls(np.column_stack([points, polyline_headings(points)]))

    @property
    def length(self) -> float:
        return float(self.progress[-1])

    def interpolate(self, s: np.ndarray) -> np.ndarray:
        """Poses ``(..., 3)`` at arc lengths ``s`` (clipped to the path)."""
        s = np.clip(np.asarray(s, dtype=np.float64), 0.0, self.length)
        return np.stack([np.interp(s, self.progress, self.poses[:, k]) for k in range(3)], axis=-1)

    def project(self, points: np.ndarray) -> np.ndarray:
        """Arc length of the closest path point to each of ``points`` ``(..., 2)``."""
        points = np.asarray(points, dtype=np.float64)
        flat = points.reshape(-1, 2)
        a = self.poses[:-1, :2]
        ab = self.poses[1:, :2] - a
        ap = flat[:, None] - a[None]
        seg_len2 = np.maximum((ab * ab).sum(-1), 1e-12)
        t = np.clip((ap * ab[None]).sum(-1) / seg_len2, 0.0, 1.0)
        dist2 = ((ap - t[..., None] * ab[None]) ** 2).sum(-1)
        best = dist2.argmin(axis=1)
        s = self.progress[best] + t[np.arange(len(flat)), best] * np.sqrt(seg_len2[best])
        return s.reshape(points.shape[:-1])

    def offset(self, lateral: float) -> Path:
        """The parallel path ``lateral`` metres to the left (negative: right)."""
        h = self.poses[:, 2]
        shifted = self.poses.copy()
        shifted[:, 0] -= lateral * np.sin(h)
        shifted[:, 1] += lateral * np.cos(h)
        return Path(shifted)


def polyline_headings(points: np.ndarray) -> np.ndarray:
    """Heading of each point of ``(K, 2)``: its outgoing segment, the last point its incoming one."""
    diff = np.diff(points, axis=0)
    headings = np.arctan2(diff[:, 1], diff[:, 0])
    return np.concatenate([headings, headings[-1:]])


# Vertex tangents by central differences (np.gradient), for map import: smoother than the segment headings
# above on densely sampled, noisy centrelines.


def vertex_normals(line: np.ndarray) -> np.ndarray:
    """Unit left normals ``(N, 2)`` at the vertices of a polyline (averaged over adjacent segments)."""
    tangents = np.gradient(line, axis=0)
    tangents /= np.maximum(np.linalg.norm(tangents, axis=1, keepdims=True), 1e-9)
    return np.stack([-tangents[:, 1], tangents[:, 0]], axis=1)


def vertex_headings(line: np.ndarray) -> np.ndarray:
    """Direction ``(N,)`` of a polyline at each vertex (averaged over adjacent segments)."""
    tangents = np.gradient(line, axis=0)
    return np.arctan2(tangents[:, 1], tangents[:, 0])


def resample_polyline(line: np.ndarray, spacing: float) -> np.ndarray:
    """Points every ``spacing`` metres along a polyline, both ends kept."""
    seg = np.linalg.norm(np.diff(line, axis=0), axis=1)
    s = np.concatenate([[0.0], np.cumsum(seg)])
    if s[-1] <= 0:
        return line[:1].copy()
    samples = np.linspace(0.0, s[-1], max(2, int(np.ceil(s[-1] / spacing)) + 1))
    return np.stack([np.interp(samples, s, line[:, 0]), np.interp(samples, s, line[:, 1])], axis=1)


def drop_repeated_points(line: np.ndarray, tolerance: float = 1e-6) -> np.ndarray:
    """The polyline without vertices closer than ``tolerance`` to their predecessor."""
    keep = np.concatenate([[True], np.linalg.norm(np.diff(line, axis=0), axis=1) > tolerance])
    return line[keep]
