"""The scorer's compiled fast paths against their readable definitions: the per-polygon rasters and the
classes of the candidate grid decide only points the exact test agrees on (random points, vertices, points
on edges and a hair off them, in a local and a UTM-like frame), a batch's polygons queried scene by scene
answer as one pack of all its scenes, the one-pass ego-area flags equal the flags from dense
containment (with and without rasters, one group and several), and the fused first-contact search equals
the first True of the dense contact tensor, with all corners computed and with corners computed on demand
(`LazyObjects`, whose store of several scenes reads each scene's own boxes)."""

import numpy as np
import pytest

from navsim_lite.geometry.boxes import (
    NOT_COMPUTED,
    REQUESTED,
    LazyObjects,
    _object_row,
    _request,
    box_corners,
    centre_extents,
    contact_extents,
    corners_of_boxes,
    first_box_contacts,
    rectangles_overlap,
)
from navsim_lite.geometry.polygons import (
    _ALL_SUB_CELLS,
    _INSIDE,
    _NEAR_SHIFT,
    _OUTSIDE,
    _POLYGON_SHIFT,
    _ROLE_SHIFT,
    GRID_SUBDIVISIONS,
    SCORER_RASTER_MIN_POINTS,
    PackedPolygons,
    SceneByScenePolygons,
    strict_contains_exact,
)
from navsim_lite.metrics.ego_area import ego_area_flags, outside_corners
from navsim_lite.scene.map import Polygon
from tests.scoring.helpers import every_made

UTM = np.array([664_210.123, 3_997_345.678])


def _lane(start, heading, length=30.0, width=3.5, bend=0.02, samples=16):
    """A curved strip polygon (many short edges, like a map lane)."""
    s = np.linspace(0.0, length, samples)
    angle = heading + bend * s
    centre = start + np.cumsum(np.stack([np.cos(angle), np.sin(angle)], axis=1) * (length / samples), axis=0)
    normal = np.stack([-np.sin(angle), np.cos(angle)], axis=1) * width / 2
    return Polygon(np.concatenate([centre + normal, (centre - normal)[::-1]]))


def _polygons(offset):
    block = Polygon(
        np.array([[-20, -12], [25, -12], [25, 12], [-20, 12]], dtype=float) + offset,
        (np.array([[0, 2], [6, 2], [6, 7], [0, 7]], dtype=float) + offset,),  # a hole
    )
    lanes = [_lane(offset + [-18.0, -4.0], 0.0), _lane(offset + [-18.0, -0.5], 0.0),
             _lane(offset + [-5.0, -15.0], 1.4, bend=-0.03)]  # fmt: skip
    diamond = Polygon(np.array([[0, -10], [10, 0], [0, 10], [-10, 0]], dtype=float) + offset)
    return [block, *lanes, diamond]


def _hard_points(polygons, rng, count):
    """Random points over the polygons' area, plus every vertex, points on edges and 1e-9 m off them."""
    lo = np.min([p.exterior.min(axis=0) for p in polygons], axis=0) - 2
    hi = np.max([p.exterior.max(axis=0) for p in polygons], axis=0) + 2
    points = [rng.uniform(lo, hi, (count, 2))]
    for polygon in polygons:
        for ring in polygon.rings:
            a, b = ring, np.roll(ring, -1, axis=0)
            points.append(ring)
            for t in (0.25, 0.5, 1 / 3):
                on_edge = a + t * (b - a)
                points.extend([on_edge, on_edge + 1e-9, on_edge - 1e-9])
    return np.concatenate(points)


def _edges(polygon):
    return np.concatenate([np.stack([r, np.roll(r, -1, axis=0)], axis=1) for r in polygon.rings])


@pytest.mark.parametrize("offset", [np.zeros(2), UTM], ids=["local", "utm"])
def test_rasters_decide_only_what_the_exact_test_agrees_on(offset):
    polygons = _polygons(offset)
    pack = PackedPolygons([polygons])
    classes, origin, cell, width, height, start = pack.rasters
    points = _hard_points(polygons, np.random.default_rng(0), 40_000)
    decided = looked_up = 0
    for k, polygon in enumerate(polygons):
        exact = strict_contains_exact(_edges(polygon), points)
        q = points[:, ::-1] if pack.swap[0, k] else points
        col = ((q[:, 0] - origin[k, 0]) / cell[k]).astype(np.int64)
        row = ((q[:, 1] - origin[k, 1]) / cell[k]).astype(np.int64)
        inside_raster = (col >= 0) & (col < width[k]) & (row >= 0) & (row < height[k])
        found = np.zeros(len(points), dtype=np.uint8)
        found[inside_raster] = classes[start[k] + row[inside_raster] * width[k] + col[inside_raster]]
        assert not (exact & (found == _OUTSIDE)).any(), f"polygon {k}: raster says outside"
        assert not (~exact & (found == _INSIDE)).any(), f"polygon {k}: raster says inside"
        decided += np.count_nonzero(found != 0)
        looked_up += np.count_nonzero(inside_raster)
        assert not strict_contains_exact(_edges(polygon), polygon.exterior).any()  # vertices are outside
    assert decided > 0.7 * looked_up  # the raster settles most points (near-edge ones take the exact test)


def _all_masks(pack):
    return np.ones((4, pack.num_groups, pack.num_polygons), dtype=bool)


@pytest.mark.parametrize("offset", [np.zeros(2), UTM], ids=["local", "utm"])
def test_grid_lists_every_polygon_that_may_hold_a_point_of_the_cell(offset):
    """A cell lists a polygon, with its roles, unless the polygon holds no point of it; its sub-cells say
    inside or outside only where the exact test agrees: so area flags may trust those and skip an unlisted
    polygon."""
    polygons = _polygons(offset)
    pack = PackedPolygons([polygons])
    masks = np.random.default_rng(2).random((4, 1, pack.num_polygons)) < 0.5
    masks[1] = True  # every polygon relevant
    origin, width, height, base, cell_start, words, cell = pack.grid(masks)
    roles = np.stack([words >> (_ROLE_SHIFT + role) & 1 for role in range(4)]).astype(bool)
    assert np.array_equal(roles, masks[:, 0, words >> _POLYGON_SHIFT])
    points = _hard_points(polygons, np.random.default_rng(1), 40_000)
    col = np.floor((points[:, 0] - origin[0, 0]) / cell).astype(np.int64)
    row = np.floor((points[:, 1] - origin[0, 1]) / cell).astype(np.int64)
    sub = GRID_SUBDIVISIONS
    sub_col = np.floor((points[:, 0] - origin[0, 0]) / (cell / sub)).astype(np.int64) - sub * col
    sub_row = np.floor((points[:, 1] - origin[0, 1]) / (cell / sub)).astype(np.int64) - sub * row
    sub_bit = 1 << (sub * sub_row + sub_col)
    on_grid = (col >= 0) & (col < width[0]) & (row >= 0) & (row < height[0])
    cells = base[0] + row * width[0] + col
    counts = dict.fromkeys(["whole cell inside", "unlisted inside box", "inside", "outside", "near"], 0)
    for k, polygon in enumerate(polygons):
        exact = strict_contains_exact(_edges(polygon), points)
        word = np.full(len(points), -1)
        for i in np.flatnonzero(on_grid):
            mine = words[cell_start[cells[i]] : cell_start[cells[i] + 1]]
            listed = np.flatnonzero((mine >> _POLYGON_SHIFT) == k)
            assert len(listed) <= 1
            if len(listed):
                word[i] = mine[listed[0]]
        listed = word >= 0
        assert not (exact & ~listed).any(), f"polygon {k}: a point inside, its cell does not list it"
        inside = listed & ((word & sub_bit) != 0)
        near = listed & ((word >> _NEAR_SHIFT & sub_bit) != 0)
        outside = listed & ~inside & ~near
        assert not (inside & near).any()
        assert not (~exact & inside).any(), f"polygon {k}: a sub-cell says inside, a point is not"
        assert not (exact & outside).any(), f"polygon {k}: a sub-cell says outside, a point is inside"
        min_x, min_y, max_x, max_y = pack.bounds[0, k]
        in_box = (
            (points[:, 0] > min_x) & (points[:, 0] < max_x) & (points[:, 1] > min_y) & (points[:, 1] < max_y)
        )
        whole = ((word & _ALL_SUB_CELLS) == _ALL_SUB_CELLS) & ((word >> _NEAR_SHIFT & _ALL_SUB_CELLS) == 0)
        counts["whole cell inside"] += np.count_nonzero(listed & whole)
        counts["unlisted inside box"] += np.count_nonzero(in_box & ~listed)
        counts["inside"] += np.count_nonzero(inside)
        counts["outside"] += np.count_nonzero(outside)
        counts["near"] += np.count_nonzero(near)
    assert all(count > 1000 for count in counts.values()), counts  # each kind of answer is exercised


def test_scene_by_scene_queries_equal_those_of_the_joined_pack():
    """A batch's polygons queried scene by scene (scenes with different polygon counts; rows of the scenes
    interleaved, and in runs as a batch lays them out) answer as one pack holding all the scenes."""
    groups = [_polygons(UTM), _polygons(np.zeros(2))[:4], _polygons(UTM + 50.0)[1:]]
    joined = PackedPolygons(groups)
    by_scene = SceneByScenePolygons([PackedPolygons([polygons]) for polygons in groups])
    rng = np.random.default_rng(3)
    masks = np.zeros((4, len(groups), joined.num_polygons), dtype=bool)
    for g, polygons in enumerate(groups):
        masks[:, g, : len(polygons)] = rng.random((4, len(polygons))) < 0.7
    footprints = [_footprints(polygons, rng, 3, 41) for polygons in groups]
    for group, row in (([2, 0, 1, 0, 2, 1], [0, 0, 0, 1, 1, 1]), ([1, 1, 1, 2, 0, 0], [0, 1, 2, 0, 0, 1])):
        group = np.array(group)
        coords = np.concatenate([footprints[g][0][i : i + 1] for i, g in zip(row, group, strict=True)])
        rear = np.concatenate([footprints[g][1][i : i + 1] for i, g in zip(row, group, strict=True)])
        flags = by_scene.area_flags(coords, rear, group, masks)
        assert np.array_equal(flags, joined.area_flags(coords, rear, group, masks))
        assert flags.any() and not flags.all()
        points = coords.reshape(len(group), -1, 2)
        relevant = rng.random((len(group), 5, joined.num_polygons)) < 0.8
        inside = by_scene.contains(points, group, relevant)
        assert np.array_equal(inside, joined.contains(points, group, relevant))
        assert np.array_equal(by_scene.contains(points, group), joined.contains(points, group))
        assert inside.any()


def _dense_flags(pack, coords, rear_axles, group, masks):
    """The definition: dense strict containment of every point in every polygon, then `ego_area_flags`."""
    points = np.concatenate([coords, rear_axles[:, :, None]], axis=2)  # (R, T, 6, 2)
    num, steps = points.shape[:2]
    inside = pack.contains(points.reshape(num, steps * 6, 2), group).reshape(num, steps, 6, -1)
    lane, drivable, route, intersection = (m[group] for m in masks)
    areas = ego_area_flags(inside[:, :, :5], lane, drivable, route)
    centre = (inside[:, :, 4] & intersection[:, None]).any(axis=-1)
    rear = (inside[:, :, 5] & intersection[:, None]).any(axis=-1)
    corners_off = outside_corners(inside[:, :, :5], drivable)
    return np.concatenate([areas, centre[..., None], rear[..., None], corners_off], axis=-1)


def _footprints(polygons, rng, rows, steps):
    """Ego-sized footprints scattered over the polygons, some with corners exactly on vertices."""
    points = _hard_points(polygons, rng, rows * steps)
    centres = points[rng.integers(0, len(points), (rows, steps))]
    heading = rng.uniform(-np.pi, np.pi, (rows, steps))
    corners = box_corners(centres, heading, 2.588, 1.1485)
    vertices = np.concatenate([p.exterior for p in polygons])
    snap = rng.random((rows, steps, 4)) < 0.05
    corners[snap] = vertices[rng.integers(0, len(vertices), snap.sum())]
    coords = np.concatenate([corners, centres[:, :, None]], axis=2)
    rear = centres - 1.461 * np.stack([np.cos(heading), np.sin(heading)], axis=-1)
    return coords, rear


@pytest.mark.parametrize("rows", [3, 1 + SCORER_RASTER_MIN_POINTS // (41 * 6)], ids=["exact", "raster"])
def test_area_flags_equal_the_dense_definition(rows):
    rng = np.random.default_rng(rows)
    groups = [_polygons(UTM), _polygons(np.zeros(2))[:4]]
    pack = PackedPolygons(groups)
    masks = np.zeros((4, 2, pack.num_polygons), dtype=bool)
    for g, count in enumerate([5, 4]):
        masks[0, g, 1:4] = True  # lanes
        masks[1, g, 0] = True  # the block (with a hole) is drivable
        masks[1, g, 4:count] = True  # and the diamond, where there is one
        masks[2, g, 1:3] = True  # two lanes on the route
        masks[3, g, 4:count] = True  # the diamond is an intersection
    flags_seen = np.zeros(9, dtype=bool)
    for g, polygons in enumerate(groups):
        coords, rear = _footprints(polygons, rng, rows, 41)
        group = np.full(rows, g)
        fast = pack.area_flags(coords, rear, group, masks)
        assert np.array_equal(fast, _dense_flags(pack, coords, rear, group, masks))
        flags_seen |= fast.any(axis=(0, 1)) & ~fast.all(axis=(0, 1))
    assert flags_seen[:3].all() and flags_seen[5:].all()  # the flags vary, so the comparison means something


def test_first_box_contacts_equal_the_first_true_of_the_dense_tensor():
    rng = np.random.default_rng(7)
    rows, steps, frames, groups, objects = 30, 12, 22, 2, 8
    offsets_s = np.array([0.0, 0.3, 0.6, 0.9])
    frame_offsets = np.array([0, 3, 6, 9])
    ego_centres = np.cumsum(rng.normal(0, 1.0, (rows, steps, 2)), axis=1)
    ego_heading = rng.uniform(-np.pi, np.pi, (rows, steps))
    ego_boxes = box_corners(ego_centres, ego_heading, 2.588, 1.1485)
    ego_coords = np.concatenate([ego_boxes, ego_centres[:, :, None]], axis=2)
    velocity = rng.normal(0, 4.0, (rows, steps, 2))
    active = rng.random((rows, steps)) < 0.85
    centres = rng.uniform(-8, 8, (groups, frames, objects, 2))
    centres[0, :, :2, 0] += 60.0  # two objects far from every path, which the search skips whole
    sizes = rng.uniform(0.3, 3.0, (groups, frames, objects, 2))
    headings = rng.uniform(-np.pi, np.pi, (groups, frames, objects))
    corners = box_corners(centres, headings, sizes[..., 0], sizes[..., 1])
    boxes = np.concatenate([centres, headings[..., None], 2.0 * sizes], axis=-1)  # what `LazyObjects` reads
    radius = np.hypot(sizes[..., 0], sizes[..., 1])
    usable = rng.random((groups, frames, objects)) < 0.8
    group = rng.integers(0, groups, rows)
    ego_radius = float(np.hypot(2.588, 1.1485))
    # the kernel's ragged layout: groups' objects concatenated object-major; group 1 holds one object fewer
    counts = np.array([objects, objects - 1])
    flat = [np.concatenate([np.swapaxes(a[g], 0, 1)[: counts[g]] for g in range(groups)])
            for a in (corners, centres, radius, usable, boxes)]  # fmt: skip
    flat_corners, flat_centres, flat_radius, flat_usable, flat_boxes = [np.ascontiguousarray(a) for a in flat]
    object_start = np.concatenate([[0], np.cumsum(counts)])
    extent = contact_extents(flat_centres, flat_radius, flat_usable, ego_radius, steps, frame_offsets)

    whole = centre_extents(flat_centres, flat_radius, flat_usable)

    def searcher(
        extents=None,
    ):  # a search that keeps its results between runs, as `LazyObjects.read_by` runs it
        out = np.full((rows, objects), -2, dtype=np.int64)
        extents = (extent, np.ones(len(extent), dtype=bool)) if extents is None else extents
        return lambda store: first_box_contacts(
            ego_coords, velocity, offsets_s, frame_offsets, active, ego_radius, store, whole,
            object_start, group, *extents, out,
        )  # fmt: skip

    full = every_made(flat_corners, flat_centres, flat_radius, flat_usable)
    found = searcher()(full)
    assert full[2][0] == 0  # nothing requested
    # extents computed on demand, each one not known an empty box (read, it would hide every contact): only
    # those of objects near some row's path, as `contact_extents` gives them
    on_demand = np.full(extent.shape, [np.inf, np.inf, -np.inf, -np.inf]), np.zeros(len(extent), dtype=bool)
    assert np.array_equal(searcher(on_demand)(full), found)
    assert np.array_equal(on_demand[0][on_demand[1]], extent[on_demand[1]]) and 0 < on_demand[1].sum() < len(
        extent
    )
    # on demand, each group's boxes apart (frame-major, as a scene holds them): the store starts with every
    # object's rows made (so a run requests pairs only), a few pairs computed and every other row a box
    # covering everything, so reading a pair through a slot not computed would be a contact
    scene_boxes = [np.swapaxes(part, 0, 1) for part in np.split(flat_boxes, object_start[1:-1])]
    lazy = LazyObjects(scene_boxes, flat_usable, capacity=flat_usable.size)
    lazy.corners[:] = [[-1e6, 1e6], [-1e6, -1e6], [1e6, -1e6], [1e6, 1e6]]
    lazy.compute(*np.nonzero(rng.random(flat_usable.shape) < 0.2))
    lazy.rows_of(np.arange(len(flat_usable)))
    store = lazy.arrays()
    requests = store[2]
    requests[0] = 0
    once = searcher()(store)  # one run: some results unknown, the rest final
    assert (once == -2).any() and (once >= 0).any() and requests[0] > 0
    assert np.array_equal(once[once != -2], found[once != -2])
    listed = requests[1 : requests[0] + 1]
    assert len(np.unique(listed)) == len(listed) and (lazy.slot.flat[listed] == REQUESTED).all()  # once each
    lazy.slot.flat[listed] = NOT_COMPUTED  # as before that run
    assert np.array_equal(lazy.read_by(searcher()), found)
    assert np.array_equal(lazy.at(*np.nonzero(lazy.computed)), flat_corners[lazy.computed])  # bit for bit
    assert 0.2 < lazy.computed.mean() < 0.9  # only what the search reached
    store = lazy.arrays()
    store[2][0] = 0
    assert np.array_equal(searcher()(store), found) and store[2][0] == 0
    # from nothing made: the search makes the rows of the objects a row reaches, each from its scene's
    # boxes (the store holds two scenes), never those of the two objects far from every path
    fresh = LazyObjects(scene_boxes, flat_usable)
    assert np.array_equal(fresh.read_by(searcher()), found)
    assert (fresh.row[:2] < 0).all() and (fresh.row[2:] >= 0).any()
    usable[1, :, objects - 1] = False  # what the dense reference sees of the missing object
    # dense: every (row, step, offset, object) event, then the first in (step, offset) order
    moved = velocity[:, :, None] * offsets_s[None, None, :, None]  # (R, T, D, 2)
    frame = np.arange(steps)[:, None] + frame_offsets[None, :]  # (T, D)
    g = group[:, None, None]
    query = ego_centres[:, :, None] + moved
    distance2 = ((query[:, :, :, None] - centres[g, frame]) ** 2).sum(-1)  # (R, T, D, N)
    reach = ego_radius + radius[g, frame] + 1e-6
    near = (distance2 <= reach * reach) & usable[g, frame] & active[:, :, None, None]
    boxes = ego_boxes[:, :, None, None] + moved[:, :, :, None, None]  # (R, T, D, 1, 4, 2)
    overlap = rectangles_overlap(np.broadcast_to(boxes, (*near.shape, 4, 2)), corners[g, frame])
    events = (near & overlap).reshape(rows, steps * len(offsets_s), objects)
    expected = np.where(events.any(axis=1), events.argmax(axis=1), -1)
    assert np.array_equal(found, expected)
    assert (found >= 0).any() and (found > 0).any() and (found < 0).any()


def test_lazy_objects_of_scenes_apart_equal_each_scenes_boxes():
    """`LazyObjects` of several scenes (different object counts, one with none) reads each pair and object
    from its own scene's boxes: pairs computed over several calls (repeats, pairs computed before, a store
    that grows past its capacity) give `corners_of_boxes` of that scene's box bit for bit, each pair one
    slot; object rows made in the order asked hold its centres and half diagonals at its usable frames; a
    search stopped by an error leaves no pair and no object marked requested."""
    rng = np.random.default_rng(11)
    frames, counts = 7, [5, 0, 3, 9]
    scene_boxes = [
        np.concatenate([rng.uniform(-50, 50, (frames, n, 2)), rng.uniform(-np.pi, np.pi, (frames, n, 1)),
                        rng.uniform(0.5, 8.0, (frames, n, 3))], axis=-1)
        for n in counts
    ]  # fmt: skip
    usable = rng.random((sum(counts), frames)) < 0.7
    lazy = LazyObjects(scene_boxes, usable, capacity=2)
    expected = np.concatenate([np.swapaxes(corners_of_boxes(boxes[..., :5]), 0, 1) for boxes in scene_boxes])
    wanted = np.zeros(lazy.slot.shape, dtype=bool)
    for size in (3, 12, 40):  # the later calls repeat pairs and pairs computed before
        objects, frames_ = rng.integers(0, sum(counts), size), rng.integers(0, frames, size)
        got = lazy.at(objects, frames_)
        wanted[objects, frames_] = True
        assert np.array_equal(got, expected[objects, frames_])
    assert np.array_equal(lazy.computed, wanted) and lazy.num_computed == wanted.sum() > 2
    assert np.array_equal(np.sort(lazy.slot[wanted]), np.arange(1, wanted.sum() + 1))
    boxes = np.concatenate([np.swapaxes(boxes, 0, 1) for boxes in scene_boxes])  # object-major
    asked = np.array([15, 2, 6, 0])  # of scenes 3, 0, 2, 0: one row each, the first four (in object order)
    assert np.array_equal(lazy.rows_of(asked), [3, 1, 2, 0]) and lazy.made[0] == 4
    seen, rows = usable[asked], lazy.row[asked]
    assert np.array_equal(lazy.centres[rows][seen], boxes[asked][seen][:, :2])
    assert np.array_equal(
        lazy.radius[rows][seen], (np.hypot(boxes[..., 3], boxes[..., 4]) / 2.0)[asked][seen]
    )
    assert np.array_equal(lazy.rows_of(np.array([0, 15])), [0, 3]) and lazy.made[0] == 4  # made once

    def failing_search(store):
        _request(store[1], store[2], *np.argwhere(~wanted)[0])
        assert _object_row(store, store[3], 1) == 4  # made by the search: a row is never a request
        raise RuntimeError("stopped")

    with pytest.raises(RuntimeError):
        lazy.read_by(failing_search)
    assert np.array_equal(lazy.computed, wanted) and (lazy.slot[~wanted] == NOT_COMPUTED).all()
    assert lazy.row[1] == 4 and lazy.made[0] == 5
    assert np.array_equal(lazy.centres[4][usable[1]], boxes[1][usable[1]][:, :2])


def test_box_corners_round_as_nuplans_vectorised_translation():
    """The compiled corner arithmetic gives nuPlan's ``centre + ((lat * cos_lat) + (lon * cos))`` bit for bit
    (its float64 operations one by one, numpy's trig), for arrays of extents and for scalar ones."""
    rng = np.random.default_rng(11)
    centres = rng.normal(0.0, 300.0, (60, 7, 2))
    headings = rng.uniform(-4.0, 4.0, (60, 7))
    headings[0, :3] = [0.0, -0.0, np.pi / 2]
    for half_length, half_width in (
        (rng.uniform(0.1, 9.0, (60, 7)), rng.uniform(0.1, 2.0, (60, 7))),
        (2.588, 1.1485),
    ):
        lateral = headings + np.pi / 2.0
        expected = np.empty((60, 7, 4, 2))
        for axis, (trig, trig_lat) in enumerate(
            ((np.cos(headings), np.cos(lateral)), (np.sin(headings), np.sin(lateral)))
        ):
            for corner, (lon, lat) in enumerate(((1, 1), (-1, 1), (-1, -1), (1, -1))):
                expected[:, :, corner, axis] = centres[..., axis] + (
                    (lat * half_width) * trig_lat + (lon * half_length) * trig
                )
        assert np.array_equal(box_corners(centres, headings, half_length, half_width), expected)


def test_polygon_centroid_rounds_as_the_vectorised_triangle_fan():
    """The compiled centroid gives GEOS' fan ``sum(area2 * (p0 + pi + pi+1)) / 3 / sum(area2)``, evaluated
    array-wise in the same order, bit for bit: boxes, other polygons, and a degenerate one (NaN, no error)."""
    from navsim_lite.geometry.boxes import polygon_centroid

    rng = np.random.default_rng(12)
    for polygons in (box_corners(rng.normal(0.0, 400.0, (50, 3, 2)), rng.uniform(-4, 4, (50, 3)), 2.4, 1.0),
                     rng.normal(0.0, 5.0, (40, 9, 2))):  # fmt: skip
        polygons.reshape(-1, *polygons.shape[-2:])[0] = (
            0.0  # a degenerate polygon: all vertices at the origin
        )
        base = polygons[..., 0, :]
        cg_x = cg_y = area = np.zeros(polygons.shape[:-2])
        for i in range(1, polygons.shape[-2] - 1):
            p1, p2 = polygons[..., i, :], polygons[..., i + 1, :]
            area2 = (p1[..., 0] - base[..., 0]) * (p2[..., 1] - base[..., 1]) - (
                p2[..., 0] - base[..., 0]
            ) * (p1[..., 1] - base[..., 1])
            cg_x = cg_x + area2 * (base[..., 0] + p1[..., 0] + p2[..., 0])
            cg_y = cg_y + area2 * (base[..., 1] + p1[..., 1] + p2[..., 1])
            area = area + area2
        with np.errstate(divide="ignore", invalid="ignore"):
            expected = np.stack([cg_x / 3 / area, cg_y / 3 / area], axis=-1)
        found = polygon_centroid(polygons)
        assert np.array_equal(found, expected, equal_nan=True) and np.isnan(found.reshape(-1, 2)[0]).all()
