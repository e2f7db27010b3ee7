"""Strict point-in-polygon for map polygons (with holes), with raster prefilters.

Semantics are shapely's ``contains``: a point on an edge or vertex is *outside* (pdm-score.md §2.2). A
raster's cells are classified once as inside, outside or near an edge; only points in near-edge cells
take the exact crossing test, so a raster never changes an answer, it only skips work.

- `PolygonIndex`: one polygon list, per-polygon rasters built on demand (importers' and generators' map
  checks, red-light lanes).
- `PackedPolygons`: the scorer's. A scene's polygons are packed by one compiled pass (edges, per-polygon
  bands of edges, bounds), several scenes side by side; `PackedPolygons.area_flags` answers the ego-area
  questions of many ego footprints in one compiled pass: a uniform grid over the map lists the few
  polygons whose box meets each cell, then bounding box, raster (for many points) and the exact test on
  the edges of the point's band.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numba import njit

from navsim_lite.geometry.scene_runs import scene_runs
from navsim_lite.scene.map import FlatPolygons

# `PolygonIndex`: below this many query points the exact test on the bounding-box candidates is cheaper
# than building the rasters.
RASTER_MIN_POINTS = 4096
_RASTER_MAX_CELLS = 1 << 18
_RASTER_MIN_CELL_M = 0.05
# `PackedPolygons`: rasters built for every polygon of a scene at once, so coarser than `PolygonIndex`'s
# (a 100 m x 100 m box gets 0.4 m cells), and used from this many query points per scene on (below,
# building them costs more than the exact tests they save; measured on nuScenes maps).
RASTER_MAX_CELLS = 1 << 16
SCORER_RASTER_MIN_POINTS = 16384
# m, cell of the scorer's candidate grid (`_build_grid`): against 4 m cells, a quarter less time in the
# ego-area pass for four times the cells (a few kB more per metric-cache entry)
GRID_CELL_M = 2.0
# A cell near a polygon's boundary also says which of its 2 x 2 sub-cells are wholly inside and which the
# boundary passes near: only points in those take the exact test (half to two thirds of the exact tests of
# 2 m cells on our scenes; the grid's build of a nuScenes crop 0.8 -> 2 ms). 4 x 4 sub-cells leave a third,
# about 10 us less per scored scene, for a build of 3.5 ms, paid once per metric-cache entry and by every
# scene scored without one. Each (cell, polygon) entry is one int64 word (below).
GRID_SUBDIVISIONS = 2
_UNKNOWN, _OUTSIDE, _INSIDE = 0, 1, 2
# The word of a grid entry: sub-cells wholly inside (bits 0-15, sub-cell GRID_SUBDIVISIONS * row + col;
# all 16 for a cell wholly inside), sub-cells near the boundary (bits 16-31), the polygon's roles (bit 32 +
# `MAP_MASKS` index: lane, drivable, on-route, intersection) and its index (bits 40-62): what the ego-area
# pass reads of an entry, in one load.
_NEAR_SHIFT, _ROLE_SHIFT, _POLYGON_SHIFT = 16, 32, 40
_ALL_SUB_CELLS = (1 << 16) - 1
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
        # on the edge: its box first (cheap comparisons that almost always fail), then collinearity
        if (
            min(ay, by) <= py <= max(ay, by)
            and min(ax, bx) <= px <= max(ax, bx)
            and (bx - ax) * (py - ay) - (by - ay) * (px - ax) == 0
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


@njit(cache=True, inline="always")
def _inside_banded(px: float, py: float, k: int, bands) -> bool:
    """Strict test of one point against flat polygon ``k`` of a `PackedPolygons` (``bands``: its
    `PackedPolygons.band_arrays`), visiting only the edges of the point's band (axes swapped where the
    polygon's bands run along x). Inlined where it is called: a call handing over the eight band arrays
    was a quarter to a third of the ego-area pass of one proposal."""
    swap, band_low, band_height, band_start, band_count, band_members, edge_start, edges = bands
    if swap[k]:
        px, py = py, px
    band = min(max(np.floor((py - band_low[k]) / band_height[k]), 0.0), SLABS - 1.0)
    flat_band = k * SLABS + int(band)
    return _strictly_inside(
        px, py, edges, band_members, band_start[flat_band], band_count[flat_band], edge_start[k]
    )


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


@njit(cache=True)
def _ring_edges_flat(vertices, ring_sizes):
    """``(V, 2, 2)`` the edges of flat rings (``vertices (V, 2)``, ``ring_sizes``), edge i from vertex i to
    the next vertex of its ring."""
    edges = np.empty((len(vertices), 2, 2))
    vertex = 0
    for n in ring_sizes:
        for i in range(n):
            a, b = vertex + i, vertex + (i + 1) % n
            edges[a, 0, 0], edges[a, 0, 1] = vertices[a, 0], vertices[a, 1]
            edges[a, 1, 0], edges[a, 1, 1] = vertices[b, 0], vertices[b, 1]
        vertex += n
    return edges


@njit(cache=True)
def _swap_edges(edges, edge_start, edge_count, swap):
    """Into each polygon's band frame: x and y exchanged in the edges of the polygons with ``swap``."""
    for k in range(len(swap)):
        if swap[k]:
            for w in range(edge_start[k], edge_start[k] + edge_count[k]):
                for end in range(2):
                    edges[w, end, 0], edges[w, end, 1] = edges[w, end, 1], edges[w, end, 0]


@njit(cache=True)
def _build_bands(vertices, ring_sizes, rings_per_polygon):
    """Edges and band structure of K polygons given as flat rings (``vertices (V, 2)``, ``ring_sizes``,
    ``rings_per_polygon (K,)``, exterior first): see `PackedPolygons`. Bands run across the y-range, or
    across the x-range with the axes swapped (a reflection keeps inside and outside), whichever puts fewer
    edges in the fullest band; each band lists, in edge order, the edges whose y-range meets it."""
    num_polygons = len(rings_per_polygon)
    edges = _ring_edges_flat(vertices, ring_sizes)
    swap = np.zeros(num_polygons, dtype=np.bool_)
    band_low = np.zeros(num_polygons)
    band_height = np.ones(num_polygons)
    edge_start = np.zeros(num_polygons, dtype=np.int64)
    edge_count = np.zeros(num_polygons, dtype=np.int64)
    band_count = np.zeros((num_polygons, SLABS), dtype=np.int64)
    bounds = np.empty((num_polygons, 4))
    first_band = np.zeros(len(vertices), dtype=np.int64)
    last_band = np.zeros(len(vertices), dtype=np.int64)
    ring = vertex = e = 0
    for k in range(num_polygons):
        edge_start[k] = e
        for j in range(rings_per_polygon[k]):
            n = ring_sizes[ring]
            e += n
            if j == 0:  # the bounds are the exterior's
                for axis in range(2):
                    bounds[k, axis] = vertices[vertex : vertex + n, axis].min()
                    bounds[k, 2 + axis] = vertices[vertex : vertex + n, axis].max()
            vertex += n
            ring += 1
        start, stop = edge_start[k], e
        edge_count[k] = stop - start
        fullest = -1
        counts = np.zeros(SLABS, dtype=np.int64)
        for swapped in (False, True):
            axis = 0 if swapped else 1
            low, high = np.inf, -np.inf
            for w in range(start, stop):
                for end in range(2):
                    low, high = min(low, edges[w, end, axis]), max(high, edges[w, end, axis])
            height = (high - low) / SLABS if high > low else 1.0
            counts[:] = 0
            for w in range(start, stop):
                lo, hi = min(edges[w, 0, axis], edges[w, 1, axis]), max(edges[w, 0, axis], edges[w, 1, axis])
                first = int(min(max(np.floor((lo - low) / height), 0.0), SLABS - 1.0))
                last = int(min(max(np.floor((hi - low) / height), 0.0), SLABS - 1.0))
                counts[first : last + 1] += 1
            if fullest < 0 or counts.max() < fullest:
                fullest = counts.max()
                swap[k], band_low[k], band_height[k] = swapped, low, height
                band_count[k] = counts
                for w in range(start, stop):
                    lo = min(edges[w, 0, axis], edges[w, 1, axis])
                    hi = max(edges[w, 0, axis], edges[w, 1, axis])
                    first_band[w] = int(min(max(np.floor((lo - low) / height), 0.0), SLABS - 1.0))
                    last_band[w] = int(min(max(np.floor((hi - low) / height), 0.0), SLABS - 1.0))
    _swap_edges(edges, edge_start, edge_count, swap)
    band_start = np.zeros((num_polygons, SLABS), dtype=np.int64)
    members = np.empty(band_count.sum(), dtype=np.int32)
    m = 0
    for k in range(num_polygons):
        for band in range(SLABS):
            band_start[k, band] = m
            m += band_count[k, band]
    cursor = band_start.copy()
    for k in range(num_polygons):  # edges in order, so each band lists its edges in edge order
        start = edge_start[k]
        for w in range(start, start + edge_count[k]):
            for band in range(first_band[w], last_band[w] + 1):
                members[cursor[k, band]] = w - start
                cursor[k, band] += 1
    return edges, swap, band_low, band_height, edge_start, edge_count, band_start, band_count, members, bounds


def _band_structure(polygons) -> tuple[np.ndarray, ...]:
    """`_build_bands` of a list of `Polygon` (or `FlatPolygons`)."""
    flat = FlatPolygons.of(polygons)
    return _build_bands(flat.vertices, flat.ring_sizes, flat.ring_counts)


@njit(cache=True)
def _raster_frame(bounds, swapped, max_cells, min_cell):
    """Origin (x, y), cell size, width and height of the raster of one polygon in its band frame."""
    if swapped:
        min_x, min_y, max_x, max_y = bounds[1], bounds[0], bounds[3], bounds[2]
    else:
        min_x, min_y, max_x, max_y = bounds[0], bounds[1], bounds[2], bounds[3]
    area = max(max_x - min_x, min_cell) * max(max_y - min_y, min_cell)
    cell = max(np.sqrt(area / max_cells), min_cell)
    width = int(np.ceil((max_x - min_x) / cell)) + 3
    height = int(np.ceil((max_y - min_y) / cell)) + 3
    return min_x - cell, min_y - cell, cell, width, height


@njit(cache=True)
def _build_rasters(edges, edge_start, edge_count, swap, bounds, max_cells, min_cell):
    """Per flat polygon a raster of its bounding box (in its band frame) whose cells are _INSIDE or
    _OUTSIDE only where every point of the cell is: a cell that any edge passes within a margin of is
    _UNKNOWN, and every other cell takes the crossing parity of its centre. The margin (a thousandth of a
    cell) dwarfs the rounding of the cell arithmetic, so a lookup never decides a point the exact test
    could decide otherwise. Returns the flat classes and per polygon origin (P, 2), cell, width, height
    and start into the classes."""
    num = len(edge_count)
    origin = np.zeros((num, 2))
    cell = np.ones(num)
    width = np.zeros(num, dtype=np.int64)
    height = np.zeros(num, dtype=np.int64)
    start = np.zeros(num, dtype=np.int64)
    total = 0
    for k in range(num):
        if edge_count[k] == 0:
            continue
        origin[k, 0], origin[k, 1], cell[k], width[k], height[k] = _raster_frame(
            bounds[k], swap[k], max_cells, min_cell
        )
        start[k] = total
        total += width[k] * height[k]
    classes = np.empty(total, dtype=np.uint8)
    for k in range(num):
        if edge_count[k] == 0:
            continue
        grid = classes[start[k] : start[k] + width[k] * height[k]].reshape(height[k], width[k])
        _rasterise(edges, edge_start[k], edge_count[k], False, origin[k, 0], origin[k, 1], cell[k], grid)
    return classes, origin, cell, width, height, start


@njit(cache=True)
def _rasterise(edges, first_edge, num_edges, flip, origin_x, origin_y, size, grid, coarse=None, factor=0):
    """Classify the cells of ``grid (rows, cols)`` (cell (j, i) spans ``origin + (i, j) * size`` to
    ``origin + (i + 1, j + 1) * size``) against the polygon whose edges are ``edges[first_edge:first_edge +
    num_edges]`` (read with x and y exchanged where ``flip``): _UNKNOWN where an edge passes within a
    thousandth of a cell, else the crossing parity of the cell centre (_INSIDE or _OUTSIDE). With a
    ``coarse`` grid whose cells are ``factor`` x ``factor`` of these, only the cells of its _UNKNOWN cells
    are classified (the sub-cells of `_build_grid`; the others are left as they were)."""
    rows, cols = grid.shape
    first, second = (1, 0) if flip else (0, 1)
    # Scanline parity at the cell centres: the crossings of each row's centre line, found edge by edge over
    # the rows an edge spans (a row takes exactly the edges the straddle test admits), then sorted per row.
    row_start = np.zeros(rows + 1, dtype=np.int64)
    crossings = np.empty(0)
    for sweep in range(2):
        cursor = row_start[:-1].copy()
        for w in range(first_edge, first_edge + num_edges):
            ay, by = edges[w, 0, second] - origin_y, edges[w, 1, second] - origin_y
            low_row = max(int(np.floor(min(ay, by) / size - 0.5)) - 1, 0)
            high_row = min(int(np.floor(max(ay, by) / size - 0.5)) + 1, rows - 1)
            for j in range(low_row, high_row + 1):
                cy = (j + 0.5) * size
                if (ay > cy) != (by > cy):
                    if sweep == 0:
                        row_start[j + 1] += 1
                    else:
                        ax, bx = edges[w, 0, first] - origin_x, edges[w, 1, first] - origin_x
                        crossings[cursor[j]] = ax + (cy - ay) * (bx - ax) / (by - ay)
                        cursor[j] += 1
        if sweep == 0:
            row_start = np.cumsum(row_start)
            crossings = np.empty(row_start[-1])
    for j in range(rows):
        ordered = crossings[row_start[j] : row_start[j + 1]]
        m = len(ordered)
        for a in range(1, m):  # insertion sort in place: a row crosses a few edges
            value, b = ordered[a], a - 1
            while b >= 0 and ordered[b] > value:
                ordered[b + 1] = ordered[b]
                b -= 1
            ordered[b + 1] = value
        left = 0  # crossings at or left of the cell centre
        block = factor if factor else cols  # the columns of one coarse cell (of all, without one)
        coarse_row = j // block
        for coarse_col in range((cols + block - 1) // block):
            # (two tests: numba compiles the call without a coarse grid apart only for a bare `is not None`)
            if coarse is not None:  # noqa: SIM102
                if coarse[coarse_row, coarse_col] != _UNKNOWN:
                    continue
            for i in range(coarse_col * block, min((coarse_col + 1) * block, cols)):
                cx = (i + 0.5) * size
                while left < m and ordered[left] <= cx:
                    left += 1
                grid[j, i] = _INSIDE if (m - left) % 2 == 1 else _OUTSIDE
    margin = size * 1e-3
    for w in range(first_edge, first_edge + num_edges):
        ax, ay = edges[w, 0, first] - origin_x, edges[w, 0, second] - origin_y
        bx, by = edges[w, 1, first] - origin_x, edges[w, 1, second] - origin_y
        low_y, high_y = min(ay, by), max(ay, by)
        low_x, high_x = min(ax, bx), max(ax, bx)
        first_row = max(int(np.floor((low_y - margin) / size)), 0)
        last_row = min(int(np.floor((high_y + margin) / size)), rows - 1)
        for j in range(first_row, last_row + 1):
            y0, y1 = max(low_y, j * size - margin), min(high_y, (j + 1) * size + margin)
            if ay == by:
                x0, x1 = low_x, high_x
            else:
                x0 = ax + (y0 - ay) * (bx - ax) / (by - ay)
                x1 = ax + (y1 - ay) * (bx - ax) / (by - ay)
                x0, x1 = max(min(x0, x1), low_x), min(max(x0, x1), high_x)
            first_col = max(int(np.floor((x0 - margin) / size)), 0)
            last_col = min(int(np.floor((x1 + margin) / size)), cols - 1)
            for i in range(first_col, last_col + 1):  # a loop: a slice assignment costs more per row
                grid[j, i] = _UNKNOWN


@njit(cache=True)
def _cell_range(bounds, origin_x, origin_y, cell, width, height):
    """First and last column and row of the grid cells that the box ``bounds`` (min x, min y, max x, max y)
    meets."""
    first_col = int(np.floor((bounds[0] - origin_x) / cell))
    last_col = min(int(np.floor((bounds[2] - origin_x) / cell)), width - 1)
    first_row = int(np.floor((bounds[1] - origin_y) / cell))
    last_row = min(int(np.floor((bounds[3] - origin_y) / cell)), height - 1)
    return first_col, last_col, first_row, last_row


@njit(cache=True)
def _build_grid(bounds, masks, cell, edges, edge_start, edge_count, swap):
    """Per group a uniform grid over the bounding boxes of the polygons that the ego-area flags read under
    ``masks (4, G, K)`` (lane, drivable, on-route, intersection), each cell listing the polygons that may
    hold a point of it (CSR: ``words[cell_start[c]:cell_start[c + 1]]``, cell c = ``base[g] + row *
    width[g] + col``), one word each (`_NEAR_SHIFT`): which of the cell's sub-cells are strictly inside the
    polygon and which its boundary passes near (`_rasterise` of the cell, then of its sub-cells where the
    boundary passes near the cell); a cell wholly outside does not list it. A point strictly inside a
    polygon's box lies in a cell of its box, since the cell index is a monotone function of the
    coordinates. ``edges`` and the flat ``edge_start``, ``edge_count``, ``swap`` are the polygons' (in
    their band frames, `PackedPolygons`)."""
    num_groups, num_polygons = masks.shape[1:]
    relevant = masks[0] | masks[1] | masks[3]
    origin = np.zeros((num_groups, 2))
    width = np.zeros(num_groups, dtype=np.int64)
    height = np.zeros(num_groups, dtype=np.int64)
    base = np.zeros(num_groups, dtype=np.int64)
    total = 0
    for g in range(num_groups):
        min_x = min_y = np.inf
        max_x = max_y = -np.inf
        for k in range(num_polygons):
            if relevant[g, k]:
                min_x, min_y = min(min_x, bounds[g, k, 0]), min(min_y, bounds[g, k, 1])
                max_x, max_y = max(max_x, bounds[g, k, 2]), max(max_y, bounds[g, k, 3])
        base[g] = total
        if min_x > max_x:
            continue
        origin[g, 0], origin[g, 1] = min_x, min_y
        width[g] = int(np.floor((max_x - min_x) / cell)) + 1
        height[g] = int(np.floor((max_y - min_y) / cell)) + 1
        total += width[g] * height[g]
    # each relevant polygon's cells of its box, classified: one flat buffer, polygon by polygon
    start = np.zeros(num_groups * num_polygons + 1, dtype=np.int64)
    for g in range(num_groups):
        for k in range(num_polygons):
            size = 0
            if relevant[g, k] and edge_count[g * num_polygons + k] > 0:
                c0, c1, r0, r1 = _cell_range(
                    bounds[g, k], origin[g, 0], origin[g, 1], cell, width[g], height[g]
                )
                size = (c1 - c0 + 1) * (r1 - r0 + 1)
            start[g * num_polygons + k + 1] = start[g * num_polygons + k] + size
    cell_classes = np.empty(start[-1], dtype=np.uint8)
    counts = np.zeros(total + 1, dtype=np.int64)
    cell_start = cursor = np.zeros(1, dtype=np.int32)
    words = np.zeros(0, dtype=np.int64)
    sub = GRID_SUBDIVISIONS
    for sweep in range(2):  # classify the cells and count each cell's entries, then write them
        if sweep == 1:
            cell_start = np.cumsum(counts).astype(np.int32)
            words = np.empty(cell_start[-1], dtype=np.int64)
            cursor = cell_start[:-1].copy()
        for g in range(num_groups):
            for k in range(num_polygons):
                flat = g * num_polygons + k
                if start[flat + 1] == start[flat]:
                    continue
                c0, c1, r0, r1 = _cell_range(
                    bounds[g, k], origin[g, 0], origin[g, 1], cell, width[g], height[g]
                )
                local = cell_classes[start[flat] : start[flat + 1]].reshape(r1 - r0 + 1, c1 - c0 + 1)
                local_x, local_y = origin[g, 0] + c0 * cell, origin[g, 1] + r0 * cell
                if sweep == 0:
                    _rasterise(edges, edge_start[flat], edge_count[flat], swap[flat], local_x, local_y, cell,
                               local)  # fmt: skip
                else:
                    if (local == _UNKNOWN).any():
                        sub_classes = np.empty((local.shape[0] * sub, local.shape[1] * sub), dtype=np.uint8)
                        _rasterise(edges, edge_start[flat], edge_count[flat], swap[flat], local_x, local_y,
                                   cell / sub, sub_classes, local, sub)  # fmt: skip
                    polygon = k << _POLYGON_SHIFT
                    for role in range(4):
                        polygon |= int(masks[role, g, k]) << (_ROLE_SHIFT + role)
                for row in range(r0, r1 + 1):
                    for col in range(c0, c1 + 1):
                        found = local[row - r0, col - c0]
                        if found == _OUTSIDE:
                            continue
                        c = base[g] + row * width[g] + col
                        if sweep == 0:
                            counts[c + 1] += 1
                            continue
                        word = polygon | _ALL_SUB_CELLS
                        if found == _UNKNOWN:
                            word = polygon
                            for j in range(sub):
                                for i in range(sub):
                                    part = sub_classes[(row - r0) * sub + j, (col - c0) * sub + i]
                                    if part == _INSIDE:
                                        word |= 1 << (j * sub + i)
                                    elif part == _UNKNOWN:
                                        word |= 1 << (_NEAR_SHIFT + j * sub + i)
                        words[cursor[c]] = word
                        cursor[c] += 1
    return origin, width, height, base, cell_start, words, cell


@njit(cache=True)
def _area_flags(coords, rear_axles, group, bounds, bands, grid, rasters, use_raster):
    """``(R, T, 9)`` per step of each row, from strict containment in the polygons of its group: multiple
    lanes (more than one lane polygon holds a corner and none holds all four), non-drivable area (a corner
    in no drivable polygon), oncoming traffic (the centre in no on-route lane polygon), centre in an
    intersection, rear axle in an intersection, then corners FL, RL, RR and FR each in no drivable polygon
    (what DAC's explanations name). ``coords (R, T, 5, 2)``: corners FL, RL, RR, FR and centre;
    ``rear_axles (R, T, 2)``; ``bounds (G, K, 4)``; ``grid``: `_build_grid` under the layer masks.

    Each point is tested only against the polygons its grid cell lists, and only where a flag reads the
    answer: its sub-cell's class, then for a sub-cell near the boundary the bounding box, the raster (where
    ``use_raster``) and the exact test."""
    num_rows, num_steps = coords.shape[:2]
    num_polygons = bounds.shape[1]
    grid_origin, grid_width, grid_height, grid_base, cell_start, words, grid_cell = grid
    sub = GRID_SUBDIVISIONS
    classes, raster_origin, raster_cell, raster_width, raster_height, raster_start = rasters
    swap = bands[0]
    out = np.zeros((num_rows, num_steps, 9), dtype=np.bool_)
    out[:, :, 5:] = True  # a corner off the grid is in no polygon
    lane_ids = np.empty(4 * num_polygons + 1, dtype=np.int64)  # lanes holding some corner, and how many
    lane_corners = np.empty(4 * num_polygons + 1, dtype=np.int64)
    for r in range(num_rows):
        g = group[r]
        for t in range(num_steps):
            num_lanes = corners_on_drivable = 0
            on_route = in_intersection = rear_in_intersection = False
            for point in range(6):  # 4 corners, centre, rear axle
                if point < 5:
                    px, py = coords[r, t, point, 0], coords[r, t, point, 1]
                else:
                    px, py = rear_axles[r, t, 0], rear_axles[r, t, 1]
                col = np.floor((px - grid_origin[g, 0]) / grid_cell)
                row = np.floor((py - grid_origin[g, 1]) / grid_cell)
                if not (0 <= col < grid_width[g] and 0 <= row < grid_height[g]):
                    continue
                cell = grid_base[g] + int(row) * grid_width[g] + int(col)
                # the point's sub-cell (clamped: with a cell that is not a power of two the two floors may
                # disagree by a rounding, and each sub-cell's class holds a margin beyond it)
                sub_col = int(np.floor((px - grid_origin[g, 0]) / (grid_cell / sub))) - sub * int(col)
                sub_row = int(np.floor((py - grid_origin[g, 1]) / (grid_cell / sub))) - sub * int(row)
                sub_col, sub_row = min(max(sub_col, 0), sub - 1), min(max(sub_row, 0), sub - 1)
                sub_bit = 1 << (sub_row * sub + sub_col)
                on_drivable = False
                for e in range(cell_start[cell], cell_start[cell + 1]):
                    word = words[e]
                    is_lane = (word >> _ROLE_SHIFT) & 1 != 0
                    is_drivable = (word >> (_ROLE_SHIFT + 1)) & 1 != 0
                    is_route = (word >> (_ROLE_SHIFT + 2)) & 1 != 0
                    is_intersection = (word >> (_ROLE_SHIFT + 3)) & 1 != 0
                    if point < 4:
                        wanted = is_lane or (is_drivable and not on_drivable)
                    elif point == 4:
                        wanted = (is_route and not on_route) or (is_intersection and not in_intersection)
                    else:
                        wanted = is_intersection and not rear_in_intersection
                    if not wanted:
                        continue
                    k = word >> _POLYGON_SHIFT
                    if (word >> _NEAR_SHIFT) & sub_bit:  # near the boundary: box, raster, exact test
                        if not (
                            bounds[g, k, 0] < px < bounds[g, k, 2] and bounds[g, k, 1] < py < bounds[g, k, 3]
                        ):
                            continue
                        flat = g * num_polygons + k
                        found = _UNKNOWN
                        if use_raster:
                            qx, qy = (py, px) if swap[flat] else (px, py)
                            raster_col = int((qx - raster_origin[flat, 0]) / raster_cell[flat])
                            raster_row = int((qy - raster_origin[flat, 1]) / raster_cell[flat])
                            if 0 <= raster_col < raster_width[flat] and 0 <= raster_row < raster_height[flat]:
                                found = classes[
                                    raster_start[flat] + raster_row * raster_width[flat] + raster_col
                                ]
                        if found == _OUTSIDE or (
                            found == _UNKNOWN and not _inside_banded(px, py, flat, bands)
                        ):
                            continue
                    elif not word & sub_bit:
                        continue  # the sub-cell is wholly outside
                    if point < 4:
                        on_drivable |= is_drivable
                        if is_lane:
                            seen = 0
                            while seen < num_lanes and lane_ids[seen] != k:
                                seen += 1
                            if seen == num_lanes:
                                lane_ids[seen], lane_corners[seen] = k, 0
                                num_lanes += 1
                            lane_corners[seen] += 1
                    elif point == 4:
                        on_route |= is_route
                        in_intersection |= is_intersection
                    else:
                        rear_in_intersection = True
                if point < 4:
                    corners_on_drivable += on_drivable
                    out[r, t, 5 + point] = not on_drivable
            holds_all = False
            for i in range(num_lanes):
                holds_all |= lane_corners[i] == 4
            out[r, t, 0] = num_lanes > 1 and not holds_all
            out[r, t, 1] = corners_on_drivable < 4
            out[r, t, 2] = not on_route
            out[r, t, 3] = in_intersection
            out[r, t, 4] = rear_in_intersection
    return out


class PackedPolygons:
    """Polygons of several groups (scenes) padded into one array set, for containment queries where each
    point is tested only against its own group's polygons, all groups at once.

    Bounding boxes pick the candidate (point, polygon) pairs; with many points a per-polygon raster
    settles all but the near-edge pairs (`_build_rasters`, built once per pack on first need); the rest
    take the exact crossing test, which visits only the edges of the point's band of the polygon (an edge
    can only be crossed by, or hold, a point whose y lies in the edge's y-range).

    Polygon-level arrays are ``(G, K)`` (bands ``(G, K, SLABS)``); the edges ``(total, 2, 2)`` (in each
    polygon's band frame) and the band member lists ``(total,)`` are unpadded, found through
    ``edge_start`` and ``band_start``, so that concatenating packs copies only real edges. Everything is
    built by one compiled pass over the flat rings (`_build_bands`), so packing a scene's map costs about a
    millisecond (a nuScenes crop of 150 polygons; it was ~90 ms polygon by polygon)."""

    def __init__(self, groups: list[list]):
        """``groups[s]``: the `Polygon` list of group s."""
        packs = [self._single(group) for group in groups]
        if len(packs) == 1:
            self.__dict__.update(packs[0].__dict__)
        else:
            self.__dict__.update(PackedPolygons.concatenate(packs).__dict__)

    @classmethod
    def _single(cls, polygons) -> PackedPolygons:
        out = cls.__new__(cls)
        (edges, swap, band_low, band_height, edge_start, edge_count, band_start, band_count, members,
         bounds) = _band_structure(polygons)  # fmt: skip
        out.num_groups, out.num_polygons = 1, max(len(polygons), 1)
        padded = {"swap": (swap, False), "band_low": (band_low, 0.0), "band_height": (band_height, 1.0),
                  "edge_start": (edge_start, 0), "edge_count": (edge_count, 0),
                  "band_start": (band_start, 0), "band_count": (band_count, 0)}  # fmt: skip
        for name, (values, fill) in padded.items():
            array = np.full((1, out.num_polygons, *values.shape[1:]), fill, dtype=values.dtype)
            array[0, : len(values)] = values
            setattr(out, name, array)
        out.bounds = np.tile(np.array([np.inf, np.inf, -np.inf, -np.inf]), (1, out.num_polygons, 1))
        out.bounds[0, : len(bounds)] = bounds
        out.edges, out.band_members = edges, members
        return out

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
        out.edge_count = pad_concatenate([p.edge_count for p in packs], 0)
        out.band_start = pad_concatenate(
            [p.band_start + b for p, b in zip(packs, member_base, strict=True)], 0
        )
        out.band_count = pad_concatenate([p.band_count for p in packs], 0)
        out.edges = np.concatenate([p.edges for p in packs])
        out.band_members = np.concatenate([p.band_members for p in packs])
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

    @property
    def rasters(self) -> tuple[np.ndarray, ...]:
        """The per-polygon rasters (`_build_rasters`), built on first use."""
        rasters = getattr(self, "_rasters", None)
        if rasters is None:
            rasters = self._rasters = _build_rasters(
                self.edges, self.edge_start.reshape(-1), self.edge_count.reshape(-1), self.swap.reshape(-1),
                self.bounds.reshape(-1, 4), float(RASTER_MAX_CELLS), _RASTER_MIN_CELL_M,
            )  # fmt: skip
        return rasters

    def _rasters_for(self, num_points: int) -> tuple[tuple, bool]:
        """The rasters and whether to use them: only for queries of many points per group (building a
        scene's rasters costs more than the exact test of a few thousand points)."""
        if num_points >= SCORER_RASTER_MIN_POINTS * self.num_groups:
            return self.rasters, True
        return _NO_RASTERS, False

    def contains(
        self, points: np.ndarray, group: np.ndarray, relevant: np.ndarray | None = None
    ) -> np.ndarray:
        """``(R, M, K)``: point m of row r ``points (R, M, 2)`` strictly inside polygon k of group
        ``group[r]`` (False for padding). ``relevant (R or 1, C, K)``: the pairs worth testing, per class of
        ``M // C`` consecutive points (C divides M); the others report False. None: all pairs."""
        points = np.asarray(points, dtype=np.float64)
        group = np.asarray(group, dtype=np.int64)
        if relevant is None:
            relevant = np.ones((1, 1, self.num_polygons), dtype=bool)
        if points.shape[1] % relevant.shape[1]:
            raise ValueError(f"{relevant.shape[1]} point classes do not divide {points.shape[1]} points")
        return _contains_grouped(points, group, np.ascontiguousarray(relevant), self.bounds, self.band_arrays)

    def area_flags(self, coords: np.ndarray, rear_axles: np.ndarray, group: np.ndarray, masks: np.ndarray):
        """`_area_flags` ``(R, T, 9)`` of ego footprints ``coords (R, T, 5, 2)`` and ``rear_axles (R, T,
        2)``, row r in group ``group[r]``; ``masks (4, G, K)``: lane, drivable, on-route and intersection
        polygons."""
        coords = np.ascontiguousarray(coords, dtype=np.float64)
        masks = np.ascontiguousarray(masks)
        rasters, use_raster = self._rasters_for(coords.shape[0] * coords.shape[1] * 6)
        return _area_flags(
            coords, np.ascontiguousarray(rear_axles, dtype=np.float64), np.asarray(group, dtype=np.int64),
            self.bounds, self.band_arrays, self.grid(masks), rasters, use_raster,
        )  # fmt: skip

    def grid(self, masks: np.ndarray) -> tuple:
        """`_build_grid` of the polygons that `area_flags` reads under ``masks (4, G, K)``, cached for the
        last masks asked for."""
        grid = getattr(self, "_grid", None)
        # compared as bytes: np.array_equal costs a few microseconds, a tenth of a scene's ego-area pass
        if grid is None or grid[0].shape != masks.shape or grid[0].tobytes() != masks.tobytes():
            grid = self._grid = (np.array(masks), _build_grid(
                self.bounds, masks, GRID_CELL_M, self.edges, self.edge_start.reshape(-1),
                self.edge_count.reshape(-1), self.swap.reshape(-1),
            ))  # fmt: skip
        return grid[1]

    _GRID_PARTS = ("origin", "width", "height", "base", "cell_start", "words", "cell")

    def arrays(self) -> dict[str, np.ndarray]:
        """What this single-group pack holds (and its grid, where built) as named arrays, for storing, but
        the edges (the rings' vertices again, rebuilt by `from_arrays`) and the rasters (built only for
        queries of many thousand points)."""
        if self.num_groups != 1:
            raise ValueError(f"PackedPolygons.arrays: one group only, this pack has {self.num_groups}")
        out = {
            name: np.asarray(value)
            for name, value in vars(self).items()
            if not name.startswith("_") and name != "edges"
        }
        grid = getattr(self, "_grid", None)
        if grid is not None:
            out["grid.masks"] = grid[0]
            out.update(
                {
                    f"grid.{name}": np.asarray(part)
                    for name, part in zip(self._GRID_PARTS, grid[1], strict=True)
                }
            )
        return out

    @classmethod
    def from_arrays(cls, arrays: dict[str, np.ndarray], vertices, ring_sizes) -> PackedPolygons:
        """The pack whose `arrays` these are, of the polygons given as flat rings (``vertices (V, 2)``,
        ``ring_sizes``, polygon by polygon, exterior first): the same arrays bit for bit, the edges copied
        from the vertices."""
        out = cls.__new__(cls)
        for name, value in arrays.items():
            if not name.startswith("grid."):
                setattr(out, name, int(value) if value.ndim == 0 else value)
        out.edges = _ring_edges_flat(
            np.asarray(vertices, dtype=np.float64).reshape(-1, 2), np.asarray(ring_sizes, dtype=np.int64)
        )
        _swap_edges(out.edges, out.edge_start[0], out.edge_count[0], out.swap[0])
        if "grid.masks" in arrays:
            parts = [arrays[f"grid.{name}"] for name in cls._GRID_PARTS]
            out._grid = (arrays["grid.masks"], (*parts[:-1], float(parts[-1])))
        return out


class SceneByScenePolygons:
    """Single-group `PackedPolygons` of several scenes, queried like one pack of all of them: each query
    runs scene by scene on that scene's rows and pads its polygon axis to the largest scene's. Joining
    the packs instead would copy every scene's edges, bands and grid (about 16 MB for 60 nuScenes-sized
    crops, a tenth of a batch's scoring) to save a compiled call per scene."""

    def __init__(self, packs: list[PackedPolygons]):
        if any(pack.num_groups != 1 for pack in packs):
            raise ValueError("SceneByScenePolygons: one group per pack")
        self.packs = packs
        self.num_groups = len(packs)
        self.num_polygons = max(pack.num_polygons for pack in packs)

    def _scenes(self, group: np.ndarray):
        """(scene, its rows, its pack, the rows' group in that pack) of each scene that ``group`` names."""
        group = np.asarray(group, dtype=np.int64)
        for g, rows in scene_runs(group):
            yield g, rows, self.packs[g], np.zeros(len(group[rows]), dtype=np.int64)

    def contains(
        self, points: np.ndarray, group: np.ndarray, relevant: np.ndarray | None = None
    ) -> np.ndarray:
        """`PackedPolygons.contains`, False beyond each scene's polygons."""
        points = np.asarray(points, dtype=np.float64)
        out = np.zeros((*points.shape[:2], self.num_polygons), dtype=bool)
        for _, rows, pack, own_group in self._scenes(group):
            mine = None
            if relevant is not None:
                mine = (relevant if len(relevant) == 1 else relevant[rows])[..., : pack.num_polygons]
            out[rows, :, : pack.num_polygons] = pack.contains(points[rows], own_group, mine)
        return out

    def area_flags(self, coords: np.ndarray, rear_axles: np.ndarray, group: np.ndarray, masks: np.ndarray):
        """`PackedPolygons.area_flags`, ``masks (4, S, K)`` per scene."""
        out = np.empty((*np.shape(coords)[:2], 9), dtype=bool)
        for g, rows, pack, own_group in self._scenes(group):
            scene_masks = masks[:, g : g + 1, : pack.num_polygons]
            out[rows] = pack.area_flags(coords[rows], rear_axles[rows], own_group, scene_masks)
        return out


_NO_RASTERS = (np.zeros(0, dtype=np.uint8), np.zeros((0, 2)), np.zeros(0), np.zeros(0, dtype=np.int64),
               np.zeros(0, dtype=np.int64), np.zeros(0, dtype=np.int64))  # fmt: skip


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
