"""Strict point-in-polygon for map polygons (with holes), vectorised, with a raster prefilter.

Semantics are shapely's ``contains``: a point on an edge or vertex is *outside* (pdm-score.md §2.2). Each
polygon gets a coarse grid whose cells are classified once as inside, outside or near an edge; only
points in near-edge cells (and outside the grid's bounds, which are outside) take the exact test.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numba import njit

# Below this many query points the exact test on the bounding-box candidates is cheaper than the raster.
RASTER_MIN_POINTS = 4096
_RASTER_MAX_CELLS = 1 << 18
_RASTER_MIN_CELL_M = 0.05
_UNKNOWN, _OUTSIDE, _INSIDE = 0, 1, 2
SLABS = 32  # bands per polygon; a point's exact test only visits the edges of its band


def _ring_edges(ring: np.ndarray) -> np.ndarray:
    return np.stack([ring, np.roll(ring, -1, axis=0)], axis=1)  # (E, 2, 2)


@njit(cache=True)
def _strictly_inside(px: float, py: float, edges, edge_ids, first: int, count: int, offset: int) -> bool:
    """Crossing-number test of one point against the edges ``edges[offset + edge_ids[first:first + count]]``
    (``(2, 2)`` each) of closed rings; a point on any edge counts as outside."""
    inside = False
    for w in range(first, first + count):
        e = offset + edge_ids[w]
        ax, ay, bx, by = edges[e, 0, 0], edges[e, 0, 1], edges[e, 1, 0], edges[e, 1, 1]
        # straddling implies ay != by, so the division is safe
        if (ay > py) != (by > py) and px < ax + (py - ay) * (bx - ax) / (by - ay):
            inside = not inside
        if (
            (bx - ax) * (py - ay) - (by - ay) * (px - ax) == 0
            and min(ax, bx) <= px <= max(ax, bx)
            and min(ay, by) <= py <= max(ay, by)
        ):
            return False
    return inside


@njit(cache=True)
def _contains_all_edges(edges: np.ndarray, points: np.ndarray) -> np.ndarray:
    edge_ids = np.arange(len(edges))
    out = np.empty(len(points), dtype=np.bool_)
    for i in range(len(points)):
        out[i] = _strictly_inside(points[i, 0], points[i, 1], edges, edge_ids, 0, len(edges), 0)
    return out


def strict_contains_exact(edges: np.ndarray, points: np.ndarray) -> np.ndarray:
    """Crossing-number test of ``points (M, 2)`` against the closed rings whose edges are ``(E, 2, 2)``;
    points on any edge count as outside."""
    edges = np.ascontiguousarray(edges, dtype=np.float64)
    return _contains_all_edges(edges, np.ascontiguousarray(points, dtype=np.float64).reshape(-1, 2))


@njit(cache=True)
def _inside_banded(px: float, py: float, k: int, bands) -> bool:
    """Strict test of one point against flat polygon ``k`` of a `PackedPolygons` (``bands``: its
    `PackedPolygons.band_arrays`), visiting only the edges of the point's band (axes swapped where the
    polygon's bands run along x)."""
    swap, band_low, band_height, band_start, band_count, band_members, edge_start, edges = bands
    if swap[k]:
        px, py = py, px
    band = min(max(np.floor((py - band_low[k]) / band_height[k]), 0.0), SLABS - 1.0)
    flat_band = k * SLABS + int(band)
    return _strictly_inside(
        px, py, edges, band_members, band_start[flat_band], band_count[flat_band], edge_start[k]
    )


@njit(cache=True)
def _contains_in_bands(owner: np.ndarray, points: np.ndarray, bands) -> np.ndarray:
    """Strict test of point i ``points (U, 2)`` against flat polygon ``owner[i]``."""
    out = np.empty(len(points), dtype=np.bool_)
    for i in range(len(points)):
        out[i] = _inside_banded(points[i, 0], points[i, 1], owner[i], bands)
    return out


@njit(cache=True)
def _contains_grouped(points, group, relevant, bounds, bands):
    """``(R, M, K)``: point m of row r strictly inside polygon k of group ``group[r]``, for the relevant pairs
    (``relevant (R or 1, C, K)``, per class of ``M // C`` consecutive points) inside the polygon's bounding
    box (strictly: a point on the box is outside the polygon too). Polygons whose box misses the box of all
    of a row's points are skipped whole."""
    num_rows, num_points = points.shape[:2]
    num_polygons = bounds.shape[1]
    per_class = num_points // relevant.shape[1]
    out = np.zeros((num_rows, num_points, num_polygons), dtype=np.bool_)
    for r in range(num_rows):
        g = group[r]
        relevant_row = r if relevant.shape[0] > 1 else 0
        row_min_x, row_min_y = np.inf, np.inf
        row_max_x, row_max_y = -np.inf, -np.inf
        for m in range(num_points):
            row_min_x, row_max_x = min(row_min_x, points[r, m, 0]), max(row_max_x, points[r, m, 0])
            row_min_y, row_max_y = min(row_min_y, points[r, m, 1]), max(row_max_y, points[r, m, 1])
        for k in range(num_polygons):
            min_x, min_y, max_x, max_y = bounds[g, k, 0], bounds[g, k, 1], bounds[g, k, 2], bounds[g, k, 3]
            if not (min_x < row_max_x and row_min_x < max_x and min_y < row_max_y and row_min_y < max_y):
                continue
            for c in range(relevant.shape[1]):
                if not relevant[relevant_row, c, k]:
                    continue
                for m in range(c * per_class, (c + 1) * per_class):
                    px, py = points[r, m, 0], points[r, m, 1]
                    if min_x < px < max_x and min_y < py < max_y:
                        out[r, m, k] = _inside_banded(px, py, g * num_polygons + k, bands)
    return out


@dataclass
class _Raster:
    origin: np.ndarray  # (2,)
    cell: float
    classes: np.ndarray  # (H, W) uint8


class PolygonIndex:
    """Strict containment of points in K polygons. ``contains(points (M, 2)) -> (K, M)`` bool."""

    def __init__(self, polygons):
        self.polygons = list(polygons)
        self.edges = [
            np.concatenate([_ring_edges(ring) for ring in polygon.rings], axis=0) for polygon in self.polygons
        ]
        bounds = [polygon.bounds() for polygon in self.polygons]
        self.bounds = np.array(bounds, dtype=np.float64).reshape(-1, 4)
        self._rasters: list[_Raster | None] = [None] * len(self.polygons)

    def __len__(self) -> int:
        return len(self.polygons)

    def _raster(self, index: int) -> _Raster:
        raster = self._rasters[index]
        if raster is None:
            raster = self._rasters[index] = self._build_raster(index)
        return raster

    def _build_raster(self, index: int) -> _Raster:
        min_x, min_y, max_x, max_y = self.bounds[index]
        area = max(max_x - min_x, _RASTER_MIN_CELL_M) * max(max_y - min_y, _RASTER_MIN_CELL_M)
        cell = max(float(np.sqrt(area / _RASTER_MAX_CELLS)), _RASTER_MIN_CELL_M)
        origin = np.array([min_x - cell, min_y - cell])
        width = int(np.ceil((max_x - min_x) / cell)) + 3
        height = int(np.ceil((max_y - min_y) / cell)) + 3
        edges = self.edges[index] - origin  # (E, 2, 2) relative to the raster origin
        # Cells an edge passes through (sampled every half cell) and their 8 neighbours may meet the
        # boundary; every other cell lies wholly inside or outside, which its centre decides.
        lengths = np.hypot(*(edges[:, 1] - edges[:, 0]).T)
        samples = np.ceil(lengths / (cell / 2)).astype(np.int64) + 1
        owner = np.repeat(np.arange(len(edges)), samples)
        t = (np.arange(samples.sum()) - np.repeat(np.cumsum(samples) - samples, samples)) / np.repeat(
            samples - 1, samples
        )
        xy = edges[owner, 0] + t[:, None] * (edges[owner, 1] - edges[owner, 0])
        cols, rows = (xy[:, 0] / cell).astype(np.int64), (xy[:, 1] / cell).astype(np.int64)
        near = np.zeros((height, width), dtype=bool)
        for dr in (-1, 0, 1):
            for dc in (-1, 0, 1):
                near[np.clip(rows + dr, 0, height - 1), np.clip(cols + dc, 0, width - 1)] = True
        # Scanline parity at the cell centres: crossings of a ray to +x with the edges straddling the row.
        centre_y = (np.arange(height) + 0.5) * cell
        ay, by = edges[None, :, 0, 1], edges[None, :, 1, 1]
        ax, bx = edges[None, :, 0, 0], edges[None, :, 1, 0]
        straddles = (ay > centre_y[:, None]) != (by > centre_y[:, None])
        with np.errstate(divide="ignore", invalid="ignore"):
            x_cross = ax + (centre_y[:, None] - ay) * (bx - ax) / (by - ay)
        span = (width + 4) * cell + 2.0  # rows stay ordered: every value lies in [-1, (width + 3) * cell]
        keyed = np.sort(np.where(straddles, x_cross, -1.0), axis=1) + (np.arange(height) * span)[:, None]
        centre_x = (np.arange(width) + 0.5) * cell
        queries = centre_x[None, :] + (np.arange(height) * span)[:, None]
        right_of = (np.arange(1, height + 1) * len(edges))[:, None] - np.searchsorted(
            keyed.ravel(), queries, side="right"
        )
        classes = np.where(right_of % 2 == 1, _INSIDE, _OUTSIDE).astype(np.uint8)
        classes[near] = _UNKNOWN
        return _Raster(origin, cell, classes)

    def contains(self, points: np.ndarray) -> np.ndarray:
        points = np.asarray(points, dtype=np.float64).reshape(-1, 2)
        out = np.zeros((len(self.polygons), len(points)), dtype=bool)
        use_raster = len(points) >= RASTER_MIN_POINTS
        for index in range(len(self.polygons)):
            min_x, min_y, max_x, max_y = self.bounds[index]
            candidates = np.flatnonzero(
                (points[:, 0] > min_x)
                & (points[:, 0] < max_x)
                & (points[:, 1] > min_y)
                & (points[:, 1] < max_y)
            )
            if len(candidates) == 0:
                continue
            if use_raster:
                raster = self._raster(index)
                cells = ((points[candidates] - raster.origin) / raster.cell).astype(int)
                classes = raster.classes[cells[:, 1], cells[:, 0]]
                out[index, candidates[classes == _INSIDE]] = True
                candidates = candidates[classes == _UNKNOWN]
            out[index, candidates] = strict_contains_exact(self.edges[index], points[candidates])
        return out


def pad_concatenate(arrays: list[np.ndarray], fill) -> np.ndarray:
    """Concatenate arrays along axis 0 after padding the one axis whose size differs between them (packs
    differ only in their object, polygon or segment axis) to the largest size with ``fill``."""
    shapes = np.array([a.shape for a in arrays])
    varying = 1 + np.flatnonzero((shapes[:, 1:] != shapes[0, 1:]).any(axis=0))
    if len(varying) == 0:
        return np.concatenate(arrays).astype(arrays[0].dtype, copy=False)
    if len(varying) > 1:
        raise ValueError(
            f"pad_concatenate: arrays may differ in one axis after the first, got {shapes.tolist()}"
        )
    axis = int(varying[0])
    out = np.full((shapes[:, 0].sum(), *shapes[0, 1:axis], shapes[:, axis].max(), *shapes[0, axis + 1 :]),
                  fill, dtype=arrays[0].dtype)  # fmt: skip
    padded = out.swapaxes(1, axis)  # a view with the padded axis second
    start = 0
    for a, rows, size in zip(arrays, shapes[:, 0].tolist(), shapes[:, axis].tolist(), strict=True):
        padded[start : start + rows, :size] = a.swapaxes(1, axis)
        start += rows
    return out


def polygon_bands(polygon) -> tuple[np.ndarray, bool, float, float, np.ndarray, np.ndarray]:
    """Band structure of one polygon for the exact test: its edges ``(E, 2, 2)`` (axes swapped if the bands
    run along x), whether swapped, the band origin and height, and per band the member edge indices
    ``(SLABS, W)`` with their counts ``(SLABS,)``. Bands run across the y-range, or the x-range with the axes
    swapped (a reflection keeps inside and outside), whichever puts fewer edges in the fullest band."""
    edges = np.concatenate([_ring_edges(r) for r in polygon.rings])
    best = None
    for swap in (False, True):
        oriented = edges[..., ::-1] if swap else edges
        low, high = oriented[..., 1].min(), oriented[..., 1].max()
        height = (high - low) / SLABS if high > low else 1.0
        first = np.clip(np.floor((oriented[:, :, 1].min(axis=1) - low) / height), 0, SLABS - 1)
        last = np.clip(np.floor((oriented[:, :, 1].max(axis=1) - low) / height), 0, SLABS - 1)
        bands = np.arange(SLABS)[:, None]
        membership = (first[None] <= bands) & (last[None] >= bands)  # (SLABS, E)
        counts = membership.sum(axis=1)
        if best is None or counts.max() < best[0]:
            members = np.argsort(~membership, axis=1, kind="stable")[:, : max(1, counts.max())]
            best = (counts.max(), oriented, swap, low, height, members.astype(np.int32), counts)
    return best[1:]


class PackedPolygons:
    """Polygons of several groups (scenes) padded into one array set, for containment queries where each
    point is tested only against its own group's polygons, all groups at once.

    ``contains(points (R, M, 2), group (R,)) -> (R, M, K)`` strict containment in polygon k of group
    ``group[r]`` (False for padding). Bounding boxes pick the candidate (point, polygon) pairs; with many
    candidates per polygon a per-polygon raster settles all but the near-edge pairs; the rest take the exact
    crossing test, which visits only the edges of the point's band of the polygon (an edge can only be
    crossed by, or hold, a point whose y lies in the edge's y-range)."""

    def __init__(self, groups: list[list], bands: list[list] | None = None, indexes: list | None = None):
        """``bands[s][k]``: `polygon_bands` of polygon k of group s and ``indexes[s]``: the `PolygonIndex` of
        group s (holding its rasters), if already built (both are cached per map).

        Polygon-level arrays are ``(G, K)`` (bands ``(G, K, SLABS)``); the edges ``(total, 2, 2)`` and the band
        member lists ``(total,)`` are unpadded, found through ``edge_start`` and ``band_start``, so that
        concatenating packs copies only real edges."""
        bands = bands or [[polygon_bands(p) for p in g] for g in groups]
        self.num_groups = len(groups)
        self.num_polygons = max([len(g) for g in groups] + [1])
        shape = (self.num_groups, self.num_polygons)
        self.bounds = np.tile(np.array([np.inf, np.inf, -np.inf, -np.inf]), (*shape, 1))
        self.swap = np.zeros(shape, dtype=bool)
        self.band_low = np.zeros(shape)
        self.band_height = np.ones(shape)
        self.edge_start = np.zeros(shape, dtype=np.int64)
        self.band_start = np.zeros((*shape, SLABS), dtype=np.int64)
        self.band_count = np.zeros((*shape, SLABS), dtype=np.int64)
        edges_list, members_list = [np.zeros((0, 2, 2))], [np.zeros(0, dtype=np.int32)]
        num_edges = num_members = 0
        for s, group in enumerate(groups):
            for k, polygon in enumerate(group):
                edges, swap, low, height, members, counts = bands[s][k]
                self.bounds[s, k] = polygon.bounds()
                self.swap[s, k], self.band_low[s, k], self.band_height[s, k] = swap, low, height
                self.edge_start[s, k] = num_edges
                self.band_start[s, k] = num_members + np.cumsum(counts) - counts
                self.band_count[s, k] = counts
                edges_list.append(edges)
                members_list.append(members[np.arange(members.shape[1])[None, :] < counts[:, None]])
                num_edges += len(edges)
                num_members += int(counts.sum())
        self.edges = np.concatenate(edges_list).astype(np.float64, copy=False)
        self.band_members = np.concatenate(members_list).astype(np.int32, copy=False)
        self.indexes = indexes or [PolygonIndex(group) for group in groups]

    @classmethod
    def concatenate(cls, packs: list[PackedPolygons]) -> PackedPolygons:
        """One pack holding the groups of several packs (padding with never-matching polygons)."""
        out = cls.__new__(cls)
        out.num_groups = sum(p.num_groups for p in packs)
        out.num_polygons = max(p.num_polygons for p in packs)
        out.bounds = pad_concatenate([p.bounds for p in packs], np.inf)
        out.bounds[..., 2:] = np.where(np.isinf(out.bounds[..., :2]), -np.inf, out.bounds[..., 2:])
        out.swap = pad_concatenate([p.swap for p in packs], False)
        out.band_low = pad_concatenate([p.band_low for p in packs], 0.0)
        out.band_height = pad_concatenate([p.band_height for p in packs], 1.0)
        edge_base = np.cumsum([0] + [len(p.edges) for p in packs[:-1]])
        member_base = np.cumsum([0] + [len(p.band_members) for p in packs[:-1]])
        out.edge_start = pad_concatenate([p.edge_start + b for p, b in zip(packs, edge_base, strict=True)], 0)
        out.band_start = pad_concatenate(
            [p.band_start + b for p, b in zip(packs, member_base, strict=True)], 0
        )
        out.band_count = pad_concatenate([p.band_count for p in packs], 0)
        out.edges = np.concatenate([p.edges for p in packs])
        out.band_members = np.concatenate([p.band_members for p in packs])
        out.indexes = [index for p in packs for index in p.indexes]
        return out

    @property
    def band_arrays(self) -> tuple[np.ndarray, ...]:
        """What the compiled test reads, indexed by one flat (group, polygon[, band]) index: swap, band low,
        band height, band start, band count, then the band members, the polygons' first edges and the edges."""
        flat = getattr(self, "_band_arrays", None)
        if flat is None:
            flat = self._band_arrays = (
                self.swap.reshape(-1), self.band_low.reshape(-1), self.band_height.reshape(-1),
                self.band_start.reshape(-1), self.band_count.reshape(-1), self.band_members,
                self.edge_start.reshape(-1), self.edges,
            )  # fmt: skip
        return flat

    def _exact(self, group: np.ndarray, polygon: np.ndarray, points: np.ndarray) -> np.ndarray:
        """Exact strict test of pairs (point i, polygon ``polygon[i]`` of group ``group[i]``)."""
        owner = group * self.num_polygons + polygon  # flat (group, polygon)
        return _contains_in_bands(owner, np.ascontiguousarray(points, dtype=np.float64), self.band_arrays)

    def contains(
        self, points: np.ndarray, group: np.ndarray, relevant: np.ndarray | None = None
    ) -> np.ndarray:
        """``relevant (R or 1, C, K)``: the pairs worth testing, per class of ``M // C`` consecutive points (C
        divides M); the others report False. None: all pairs."""
        points = np.asarray(points, dtype=np.float64)
        group = np.asarray(group, dtype=np.int64)
        if relevant is None:
            relevant = np.ones((1, 1, self.num_polygons), dtype=bool)
        if points.shape[1] % relevant.shape[1]:
            raise ValueError(f"{relevant.shape[1]} point classes do not divide {points.shape[1]} points")
        if self.num_groups == 1 and points.shape[0] * points.shape[1] >= RASTER_MIN_POINTS:
            return self._contains_single_group(points, relevant)
        return _contains_grouped(points, group, np.ascontiguousarray(relevant), self.bounds, self.band_arrays)

    def _contains_single_group(self, points: np.ndarray, relevant: np.ndarray) -> np.ndarray:
        """Many points ``(R, M, 2)`` of one group: per polygon, the relevant point columns (a view when they
        are contiguous), a bounding-box filter, the raster away from the boundary and the exact test for
        the rest. The coordinates are split into contiguous column-major x and y arrays once."""
        num_rows, num_columns = points.shape[:2]
        out = np.zeros((num_columns, num_rows, self.num_polygons), dtype=bool)
        xs = np.ascontiguousarray(points[..., 0].T)  # (M, R)
        ys = np.ascontiguousarray(points[..., 1].T)
        relevant = np.repeat(relevant, num_columns // relevant.shape[1], axis=1)  # (R or 1, M, K)
        index = self.indexes[0]
        for k in range(len(index)):
            if relevant.shape[0] == 1:
                columns = np.flatnonzero(relevant[0, :, k])
                if len(columns) == 0:
                    continue
                block = slice(columns[0], columns[-1] + 1)
                contiguous = columns[-1] - columns[0] + 1 == len(columns)
                selection = block if contiguous else columns
                row_mask = None
            else:
                columns, block, selection = np.arange(num_columns), slice(None), slice(None)
                row_mask = relevant[:, :, k].T.reshape(-1)
                contiguous = True
            x, y = xs[selection].reshape(-1), ys[selection].reshape(-1)
            min_x, min_y, max_x, max_y = self.bounds[0, k]
            mask = x > min_x
            mask &= x < max_x
            mask &= y > min_y
            mask &= y < max_y
            if row_mask is not None:
                mask &= row_mask
            candidates = np.flatnonzero(mask)
            found = np.zeros(len(x), dtype=bool)
            if len(candidates) >= RASTER_MIN_POINTS:
                raster = index._raster(k)
                cols = ((x[candidates] - raster.origin[0]) / raster.cell).astype(np.int64)
                rows = ((y[candidates] - raster.origin[1]) / raster.cell).astype(np.int64)
                classes = raster.classes[rows, cols]
                found[candidates[classes == _INSIDE]] = True
                candidates = candidates[classes == _UNKNOWN]
            polygon = np.full(len(candidates), k, dtype=np.int64)
            pairs = np.stack([x[candidates], y[candidates]], axis=-1)
            found[candidates] = self._exact(np.zeros_like(polygon), polygon, pairs)
            if contiguous:
                out[block, :, k] = found.reshape(-1, num_rows)
            else:
                out[columns, :, k] = found.reshape(-1, num_rows)
        return out.transpose(1, 0, 2)


# The even-odd family: plain point-in-polygon and distance tests for the planner (boundary points fall
# either way); the scorer's strict containment above reproduces GEOS's boundary semantics instead.


def points_in_ring(points: np.ndarray, ring: np.ndarray) -> np.ndarray:
    """Even-odd test of points ``(M, 2)`` against a closed ring ``(K, 2)``; returns ``(M,)`` bool."""
    points = np.asarray(points, dtype=np.float64).reshape(-1, 2)
    x, y = points[:, 0:1], points[:, 1:2]
    a = ring
    b = np.roll(ring, -1, axis=0)
    crosses = (a[:, 1] > y) != (b[:, 1] > y)
    with np.errstate(divide="ignore", invalid="ignore"):
        x_at = a[:, 0] + (y - a[:, 1]) * (b[:, 0] - a[:, 0]) / (b[:, 1] - a[:, 1])
    return (crosses & (x < x_at)).sum(axis=1) % 2 == 1


def points_in_polygon(points: np.ndarray, polygon) -> np.ndarray:
    """Points ``(M, 2)`` inside the exterior and outside every hole; ``(M,)`` bool."""
    inside = points_in_ring(points, polygon.exterior)
    for hole in polygon.interiors:
        inside &= ~points_in_ring(points, hole)
    return inside


def distance_to_ring(points: np.ndarray, ring: np.ndarray) -> np.ndarray:
    """Distance of points ``(M, 2)`` to the closed ring's boundary ``(K, 2)``; ``(M,)``."""
    points = np.asarray(points, dtype=np.float64).reshape(-1, 2)
    a = ring[None]
    ab = np.roll(ring, -1, axis=0)[None] - a
    ap = points[:, None] - a
    t = np.clip((ap * ab).sum(-1) / np.maximum((ab * ab).sum(-1), 1e-12), 0.0, 1.0)
    return np.linalg.norm(ap - t[..., None] * ab, axis=-1).min(axis=1)


def distance_to_polygon(points: np.ndarray, polygon) -> np.ndarray:
    """0 inside the polygon, else the distance to its boundary; ``(M,)``."""
    points = np.asarray(points, dtype=np.float64).reshape(-1, 2)
    dist = np.min([distance_to_ring(points, ring) for ring in polygon.rings], axis=0)
    return np.where(points_in_polygon(points, polygon), 0.0, dist)


class PolygonSet:
    """Many polygons with bounding boxes, for even-odd point queries over all of them at once (the
    importers' map checks)."""

    def __init__(self, polygons):
        self.polygons = list(polygons)
        bounds = np.array([p.bounds() for p in self.polygons]).reshape(-1, 4)
        self.lo, self.hi = bounds[:, :2], bounds[:, 2:]

    def __len__(self) -> int:
        return len(self.polygons)

    def contains(self, points: np.ndarray) -> np.ndarray:
        """``(P, K)`` bool: point p lies inside polygon k."""
        points = np.asarray(points, dtype=np.float64).reshape(-1, 2)
        out = np.zeros((len(points), len(self.polygons)), dtype=bool)
        in_box = ((points[:, None, :] >= self.lo) & (points[:, None, :] <= self.hi)).all(axis=-1)
        for k in np.flatnonzero(in_box.any(axis=0)):
            rows = np.flatnonzero(in_box[:, k])
            out[rows, k] = points_in_polygon(points[rows], self.polygons[k])
        return out

    def contains_any(self, points: np.ndarray) -> np.ndarray:
        return self.contains(points).any(axis=1)


def convex_hull(points: np.ndarray) -> np.ndarray | None:
    """Counter-clockwise hull ring of ``(P, 2)`` points, or None when they are (nearly) collinear."""
    from scipy.spatial import (  # only the importers need it: keep scoring's import light
        ConvexHull,
        QhullError,
    )

    points = np.unique(np.round(np.asarray(points, dtype=np.float64), 6), axis=0)
    if len(points) < 3:
        return None
    try:
        hull = ConvexHull(points)
    except QhullError:
        return None
    return points[hull.vertices]


def ring_area(ring: np.ndarray) -> float:
    """Shoelace area of a closed ring ``(K, 2)``."""
    x, y = ring[:, 0], ring[:, 1]
    return 0.5 * float(abs(np.dot(x, np.roll(y, -1)) - np.dot(y, np.roll(x, -1))))
