"""The static world: polygon triangulation, clutter placement, markings from boundary types."""

from __future__ import annotations

import numpy as np
import pytest
from matplotlib.path import Path as MplPath

from navsim_lite.scene import BoundaryType, MapLayer
from navsim_lite.sensors import Surface
from navsim_lite.sensors.mesh import clean_ring, triangulate_ring
from navsim_lite.sensors.world import StaticWorld, lane_marking
from tests.fixtures.roads import intersection_map

CLUTTER = (Surface.BUILDING, Surface.POLE, Surface.TREE)


def _area(points: np.ndarray) -> float:
    x, y = points[:, 0], points[:, 1]
    return 0.5 * abs(float(np.dot(x, np.roll(y, -1)) - np.dot(np.roll(x, -1), y)))


@pytest.mark.parametrize(
    "ring",
    [
        [[0, 0], [4, 0], [4, 1], [1, 1], [1, 3], [0, 3]],  # L
        [[0, 0], [5, 0], [5, 4], [4, 4], [4, 1], [1, 1], [1, 4], [0, 4]],  # U, clockwise after reversal
        [[0, 0], [0, 4], [1, 4], [1, 1], [4, 1], [4, 4], [5, 4], [5, 0]],  # the U clockwise
    ],
)
def test_ear_clipping_covers_concave_polygons_exactly(ring):
    ring = clean_ring(np.array(ring, dtype=float))
    triangles = triangulate_ring(ring)
    assert len(triangles) == len(ring) - 2
    assert sum(_area(ring[t]) for t in triangles) == pytest.approx(_area(ring))
    centroids = ring[triangles].mean(axis=1)
    assert MplPath(ring).contains_points(centroids).all()  # no triangle outside the polygon


@pytest.fixture(scope="module")
def junction():
    return intersection_map()


def _clutter_vertices(world: StaticWorld) -> np.ndarray:
    mesh = world.mesh
    faces = mesh.faces[np.isin(mesh.surface, [int(s) for s in CLUTTER])]
    return mesh.vertices[np.unique(faces)]


def test_clutter_stays_off_roads_and_walkways(junction):
    vertices = _clutter_vertices(StaticWorld.build(junction, seed=3))
    assert len(vertices) > 100
    layers = (MapLayer.ROADBLOCK, MapLayer.INTERSECTION, MapLayer.WALKWAYS, MapLayer.CROSSWALK)
    for layer in layers:
        for _, polygon in junction.polygons_of(layer):
            assert not MplPath(polygon.exterior).contains_points(vertices[:, :2]).any()


def test_clutter_is_deterministic_for_a_seed(junction):
    first = _clutter_vertices(StaticWorld.build(junction, seed=3))
    assert np.array_equal(first, _clutter_vertices(StaticWorld.build(junction, seed=3)))
    assert not np.array_equal(first, _clutter_vertices(StaticWorld.build(junction, seed=4)))


def test_markings_follow_boundary_types():
    boundary = np.column_stack([np.linspace(0.0, 90.0, 10), np.zeros(10)])
    assert lane_marking(boundary, BoundaryType.NONE) == []
    (solid,) = lane_marking(boundary, BoundaryType.SOLID)
    dashes = lane_marking(boundary, BoundaryType.DASHED)
    assert len(dashes) == 10  # 3 m dashes every 9 m over 90 m
    painted = sum(np.ptp(v[:, 0]) for v, _ in dashes)
    assert painted == pytest.approx(30.0) and np.ptp(solid[0][:, 0]) == pytest.approx(90.0)


def test_pure_python_backend_agrees_with_embree():
    from navsim_lite.sensors import LidarConfig
    from navsim_lite.sensors.lidar import beam_directions
    from navsim_lite.sensors.raycast import RayCaster
    from navsim_lite.sensors.world import tick_world
    from tests.fixtures.roads import car, log_on_map

    log = log_on_map(intersection_map(), ego_start=(-30.0, -1.75, 0.0), objects=[car("a", -10.0, -1.75)])
    world = tick_world(StaticWorld.build(log.map, seed=1), log, 0, radius=60.0)
    directions, _ = beam_directions(LidarConfig(beams=4, azimuth_steps=64))
    origin = np.array([1.5, 0.0, 2.0])
    embree = RayCaster(world, backend="embree").cast(origin, directions, 80.0)
    triangle = RayCaster(world, backend="triangle").cast(origin, directions, 80.0)
    assert (embree.face >= 0).sum() > 100
    hit = embree.face >= 0
    assert np.array_equal(hit, triangle.face >= 0)
    assert np.allclose(embree.distance[hit], triangle.distance[hit], atol=1e-4)
    same_class = world.surface[embree.face[hit]] == world.surface[triangle.face[hit]]
    assert same_class.all()
