"""Geometry without shapely: strict containment (with the raster prefilter), box overlap, centroids,
polyline projection and the unclipped relative angle."""

import numpy as np
import pytest

from navsim_lite.geometry.boxes import (
    box_corners,
    convex_overlap,
    polygon_centroid,
    rectangles_overlap,
    segment_overlaps_convex,
)
from navsim_lite.geometry.polygons import PackedPolygons, PolygonIndex, strict_contains_exact
from navsim_lite.geometry.polylines import PackedPolylines, Polyline, SceneByScenePolylines
from navsim_lite.geometry.se2 import fused_multiply_add, relative_angle
from navsim_lite.scene.map import Polygon
from tests.scoring.helpers import every_made

SQUARE = Polygon([[0, 0], [10, 0], [10, 10], [0, 10]], ([[3, 3], [6, 3], [6, 6], [3, 6]],))
STAR = Polygon(
    np.stack(
        [
            (10 + 3 * np.sin(5 * np.linspace(0, 2 * np.pi, 60, endpoint=False)))
            * np.cos(np.linspace(0, 2 * np.pi, 60, endpoint=False)),
            (10 + 3 * np.sin(5 * np.linspace(0, 2 * np.pi, 60, endpoint=False)))
            * np.sin(np.linspace(0, 2 * np.pi, 60, endpoint=False)),
        ],
        axis=1,
    )
)


def test_boundary_points_are_outside_and_holes_are_excluded():
    index = PolygonIndex([SQUARE])
    points = np.array([[5, 1], [0, 5], [10, 10], [5, 0], [4, 4], [3, 4.5], [2, 2], [11, 5]], dtype=float)
    assert index.contains(points)[0].tolist() == [True, False, False, False, False, False, True, False]


def test_raster_prefilter_agrees_with_the_exact_test():
    rng = np.random.default_rng(0)
    points = rng.uniform(-15, 15, size=(50_000, 2))
    points[:500] = np.round(points[:500])  # many on the square's edges and corners
    index = PolygonIndex([SQUARE, STAR])
    exact = np.stack([strict_contains_exact(edges, points) for edges in index.edges])
    assert np.array_equal(index.contains(points), exact)  # >= 4096 points: raster path
    packed = PackedPolygons([[SQUARE, STAR], [STAR]])
    grouped = packed.contains(np.stack([points[:2000], points[:2000]]), np.array([0, 1]))
    assert np.array_equal(grouped[0].T, exact[:, :2000])
    assert np.array_equal(grouped[1, :, 0], exact[1, :2000]) and not grouped[1, :, 1].any()


def test_box_overlap_counts_touching_and_separates_gaps():
    a = box_corners(np.array([0.0, 0.0]), np.array(0.0), 2.0, 1.0)
    touching = box_corners(np.array([4.0, 0.0]), np.array(0.0), 2.0, 1.0)
    apart = box_corners(np.array([4.001, 0.0]), np.array(0.0), 2.0, 1.0)
    rotated = box_corners(np.array([3.0, 3.0]), np.array(np.pi / 4), 2.0, 1.0)
    assert convex_overlap(a, touching) and not convex_overlap(a, apart)
    assert not convex_overlap(a, rotated)
    assert segment_overlaps_convex(np.array([2.0, -3.0]), np.array([2.0, 3.0]), a)
    assert not segment_overlaps_convex(np.array([2.1, -3.0]), np.array([2.1, 3.0]), a)


def test_rectangle_overlap_agrees_with_general_separating_axes():
    rng = np.random.default_rng(1)
    a = box_corners(rng.uniform(-5, 5, (5000, 2)), rng.uniform(-4, 4, 5000), rng.uniform(0.5, 3, 5000), 1.0)
    b = box_corners(rng.uniform(-5, 5, (5000, 2)), rng.uniform(-4, 4, 5000), 2.0, rng.uniform(0.3, 2, 5000))
    assert np.array_equal(rectangles_overlap(a, b), convex_overlap(a, b))


def test_centroid_of_a_box_is_its_centre():
    corners = box_corners(np.array([[12.5, -3.0]]), np.array([0.7]), 2.4, 1.0)
    assert np.allclose(polygon_centroid(corners), [[12.5, -3.0]], atol=1e-12)


def test_polyline_projection_follows_geos():
    line = Polyline([[0, 0], [10, 0], [10, 10]])
    points = np.array([[5, 3], [-4, 0], [12, 20], [11, 1], [10, 0]], dtype=float)
    assert np.allclose(line.project(points), [5.0, 0.0, 20.0, 11.0, 10.0])
    packed = PackedPolylines([[[0, 0], [10, 0], [10, 10]], [[0, 0], [0, 5]]])
    assert np.allclose(packed.project(points[None], np.array([0])), line.project(points)[None])
    assert np.allclose(packed.distance(np.array([[[3.0, 2.0]]]), np.array([1])), [[3.0]])


def test_chunked_projection_matches_the_brute_force_one():
    rng = np.random.default_rng(2)
    t = np.linspace(0, 6 * np.pi, 301)
    spiral = np.stack([t * np.cos(t), t * np.sin(t)], axis=1)
    zigzag = np.stack([np.arange(40.0), (np.arange(40) % 2) * 3.0], axis=1)
    packed = PackedPolylines([spiral, zigzag])
    points = rng.uniform(-20, 20, size=(2, 3000, 2))
    points[0, :100] = spiral[rng.integers(0, 301, 100)]  # on vertices: ties between two segments
    for g, line in enumerate((Polyline(spiral), Polyline(zigzag))):
        assert np.array_equal(packed.project(points[g : g + 1], np.array([g]))[0], line.project(points[g]))
        assert np.allclose(packed.distance(points[g : g + 1], np.array([g]))[0], line.distance(points[g]))


def test_relative_angle_is_not_clipped():
    """An object exactly ahead can round the dot product past 1: NAVSIM's arccos then gives NaN, and the
    object is neither ahead nor behind. The angle must not be clipped to 0."""
    rng = np.random.default_rng(3)
    headings = rng.uniform(-np.pi, np.pi, 20_000)
    distances = rng.uniform(1.0, 50.0, 20_000)
    poses = np.stack(
        [np.full_like(headings, 664400.16), np.full_like(headings, 3997301.74), headings], axis=1
    )
    points = poses[:, :2] + distances[:, None] * np.stack([np.cos(headings), np.sin(headings)], axis=1)
    angles = relative_angle(poses, points)
    assert np.isnan(angles).any()
    assert np.nanmax(angles) < 1e-6


def test_fused_multiply_add_matches_a_single_rounding():
    a, b, c = np.array([1 + 2**-30]), np.array([1 - 2**-30]), np.array([-1.0])
    assert fused_multiply_add(a, b, c)[0] == -(2.0**-60)  # a*b + c rounded twice would give 0


def test_metrics_and_simulation_do_not_import_torch_or_each_other():
    import subprocess
    import sys

    code = (
        "import sys, navsim_lite.metrics.pdms, navsim_lite.metrics.epdms, navsim_lite.simulation; "
        "import navsim_lite.scoring; "
        "bad = [m for m in ('torch', 'shapely') if m in sys.modules]; "
        "print(bad)"
    )
    assert (
        subprocess.run(
            [sys.executable, "-c", code], capture_output=True, text=True, check=True
        ).stdout.strip()
        == "[]"
    )
    code = "import sys, navsim_lite.simulation; print([m for m in sys.modules if m.startswith('navsim_lite.metrics')])"
    assert (
        subprocess.run(
            [sys.executable, "-c", code], capture_output=True, text=True, check=True
        ).stdout.strip()
        == "[]"
    )


def test_boxes_touch_polygon_without_a_corner_inside():
    from navsim_lite.geometry.boxes import boxes_touch_polygon

    strip = PolygonIndex([Polygon([[-1, -10], [1, -10], [1, 10], [-1, 10]])])  # 2 m wide, 20 m long
    boxes = box_corners(
        np.array([[0.0, 0.0], [5.0, 0.0], [0.0, 0.0]]), np.zeros(3), np.array([2.6, 2.6, 0.5]), 1.1
    )
    boxes[2] = box_corners(np.array([0.0, 0.0]), np.array(0.0), 20.0, 20.0)  # the strip wholly inside
    corners_inside = strip.contains(boxes.reshape(-1, 2))[0].reshape(3, 4).any(axis=1)
    assert corners_inside.tolist() == [
        False,
        False,
        False,
    ]  # the first box straddles the strip: no corner in it
    assert boxes_touch_polygon(boxes, strip.edges[0], corners_inside).tolist() == [True, False, True]


def test_each_angle_wrap_and_its_compiled_twin_agree():
    from navsim_lite.geometry.se2 import (
        normalize_angle,
        normalize_angle_scalar,
        wrap_angle,
        wrap_angle_scalar,
    )

    rng = np.random.default_rng(3)
    angles = np.concatenate(
        [
            rng.uniform(-20.0, 20.0, 2000),
            [0.0, np.pi, -np.pi, 2 * np.pi, -2 * np.pi, 3 * np.pi, 1e-300, -1e-17],
        ]
    )
    compiled = np.array([wrap_angle_scalar(float(a)) for a in angles])
    np.testing.assert_array_equal(compiled, wrap_angle(angles))  # bit for bit
    # numpy's vectorised sin/cos and numba's libm calls may round differently: 1 ulp at most
    compiled = np.array([normalize_angle_scalar(float(a)) for a in angles])
    np.testing.assert_array_max_ulp(compiled, normalize_angle(angles), maxulp=1)
    assert wrap_angle(np.pi) == -np.pi and normalize_angle(np.pi) == np.pi  # [-pi, pi) vs [-pi, pi]


def test_nearest_boxes_prunes_nothing_that_is_closer():
    """The bound-pruned search equals measuring every pair: random ego paths among random objects, some
    missing at some frames, several scenes; and with object rows and corners made on demand
    (`LazyObjects`), the same result from only some of the pairs' corners."""
    from navsim_lite.geometry.boxes import (
        LazyObjects,
        centre_extents,
        convex_distance,
        corners_of_boxes,
        nearest_boxes,
    )

    rng = np.random.default_rng(3)
    rows, steps, scenes, objects = 40, 12, 3, 9

    def boxes(*shape):
        centres = rng.uniform(-40.0, 40.0, (*shape, 2))
        sizes = np.stack([rng.uniform(0.4, 12.0, shape), rng.uniform(0.4, 3.0, shape)], axis=-1)
        return np.concatenate([centres, rng.uniform(-np.pi, np.pi, (*shape, 1)), sizes], axis=-1)

    ego, obj = boxes(rows, steps), boxes(scenes, steps, objects)
    usable = rng.random((scenes, steps, objects)) < 0.7
    usable[2] = False  # a scene without objects
    group = rng.integers(0, scenes, rows)
    ego_corners, obj_corners = corners_of_boxes(ego), corners_of_boxes(obj)
    counts = np.array([objects, objects - 2, objects])  # ragged: scene 1 has fewer objects
    object_start = np.concatenate([[0], np.cumsum(counts)])
    radius = np.hypot(obj[..., 3], obj[..., 4]) / 2.0
    corners, centres, radii, present, flat_boxes = [
        np.ascontiguousarray(np.concatenate([np.swapaxes(a[s], 0, 1)[: counts[s]] for s in range(scenes)]))
        for a in (obj_corners, obj[..., :2], radius, usable, obj)
    ]  # fmt: skip
    ego_radius = float(np.hypot(ego[..., 3], ego[..., 4]).max() / 2.0)  # one radius covering every ego box

    def searcher():  # a search that keeps its results between runs, as `LazyObjects.read_by` runs it
        found = np.full(rows, np.inf), np.full(rows, -2, dtype=np.int64), np.full(rows, -1, dtype=np.int64)
        return lambda objects: nearest_boxes(
            ego_corners, ego[..., :2], ego_radius, objects, centre_extents(centres, radii, present),
            object_start, group, *found,
        )  # fmt: skip

    full = every_made(corners, centres, radii, present)
    distance, step, nearest = searcher()(full)
    assert full[2][0] == 0  # nothing requested
    # on demand, each scene's boxes apart (frame-major, as a scene holds them) and a box covering everything
    # in every row of the store not yet computed: a read through a slot not computed would be 0
    scene_boxes = [np.swapaxes(part, 0, 1) for part in np.split(flat_boxes, object_start[1:-1])]
    lazy = LazyObjects(scene_boxes, present, capacity=present.size)
    lazy.corners[:] = [[-1e6, 1e6], [-1e6, -1e6], [1e6, -1e6], [1e6, 1e6]]
    for got, expected in zip(lazy.read_by(searcher()), (distance, step, nearest), strict=True):
        assert np.array_equal(got, expected)
    assert np.array_equal(lazy.at(*np.nonzero(lazy.computed)), corners[lazy.computed])
    assert (present & ~lazy.computed).any()  # not every pair is measured
    made = lazy.row >= 0  # rows the search made, each from its scene's boxes (the store holds several scenes)
    assert made.any() and np.array_equal(
        lazy.centres[lazy.row[made]][present[made]], centres[made][present[made]]
    )
    usable[1, :, objects - 2 :] = False  # what the brute force sees of scene 1's missing objects
    every = convex_distance(ego_corners[:, :, None], obj_corners[group])  # (R, T, N)
    every = np.where(usable[group], every, np.inf)
    for r in range(rows):
        if group[r] == 2:
            assert distance[r] == np.inf and step[r] == nearest[r] == -1
            continue
        assert distance[r] == pytest.approx(every[r].min(), abs=1e-12)
        assert every[r, step[r], nearest[r]] == pytest.approx(distance[r], abs=1e-12)
    assert (distance == 0).any() and (distance[np.isfinite(distance)] > 0).any()


def test_scene_by_scene_polylines_answer_as_one_pack_of_all():
    """Rows of several scenes (centrelines of different lengths), interleaved or in runs as a batch lays
    them out, measured scene by scene against each scene's own pack: as one pack holding every line."""
    rng = np.random.default_rng(8)
    lines = [np.cumsum(rng.normal(size=(n, 2)), axis=0) * 5 for n in (3, 40, 17)]
    joined = PackedPolylines(lines)
    by_scene = SceneByScenePolylines([PackedPolylines([line]) for line in lines])
    for group in ([2, 0, 1, 0, 2, 1], [1, 1, 2, 0, 0, 0]):
        group = np.array(group)
        points = rng.uniform(-40, 40, (len(group), 7, 2))
        for query in ("project", "distance"):
            expected = getattr(joined, query)(points, group)
            assert getattr(by_scene, query)(points, group).tobytes() == expected.tobytes()
