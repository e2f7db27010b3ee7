import numpy as np

from navsim_lite.cache.scene import ground_truth_objects, scene_digest, scoring_scene_from_scene
from navsim_lite.scene import TrackType
from tests.fixtures.roads import block_road_log

TOKEN = "straight-000.0015"


def test_ground_truth_objects_cover_five_seconds_at_10_hz():
    log = block_road_log(objects=[dict(x=40.0, y=0.0, speed=3.0), dict(x=60.0, y=3.5, speed=0.0)])
    log.tracks.valid[40:, 1] = False  # the second object leaves after 2.5 s
    log.tracks.types[1] = int(TrackType.EGO)  # and EGO tracks are never observations
    objects = ground_truth_objects(log.scene(TOKEN))
    assert objects.boxes.shape == (51, 1, 6)
    np.testing.assert_allclose(objects.boxes[:, 0, 0], 40.0 + 3.0 * (1.5 + 0.1 * np.arange(51)))
    assert objects.present.all()


def test_scoring_scene_holds_the_map_crop_route_and_centerline():
    scene = block_road_log(objects=[dict(x=40.0, y=0.0, speed=3.0)]).scene(TOKEN)
    scoring = scoring_scene_from_scene(scene)
    # Ego centre at x = 18.5: roadblocks B0..B2 intersect the 100 m square, B3 (x >= 150) does not.
    assert sorted(scoring.map.ids[scoring.map.layers == "ROADBLOCK"]) == ["B0", "B1", "B2"]
    assert sorted(scoring.map.ids[scoring.map.layers == "LANE"]) == ["L0", "L1", "L2", "R0", "R1", "R2"]
    assert scoring.route_lane_ids == ("R0", "L0", "R1", "L1", "R2", "L2", "R3", "L3")
    assert scoring.centerline.shape[1] == 3 and scoring.centerline[-1, 0] == 200.0
    assert scoring.observations.boxes.shape == (51, 1, 6)
    np.testing.assert_allclose(scoring.ego_rear_axle, [17.0, 0.0, 0.0])


def test_scene_digest_changes_with_content_only():
    log = block_road_log(objects=[dict(x=40.0, y=0.0, speed=3.0)])
    first = scene_digest(log.scene(TOKEN))
    assert scene_digest(log.scene(TOKEN)) == first
    log.tracks.x[30, 0] += 0.01
    assert scene_digest(log.scene(TOKEN)) != first
