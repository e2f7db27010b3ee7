"""score_plans / score_states / score_scenes: semantics, explanations, bad input, v2 terms, and the
score-cases command."""

import copy
import json

import numpy as np
import pytest

from navsim_lite.cli import main
from navsim_lite.errors import InputError
from navsim_lite.geometry.boxes import MAKE_ALL_ROWS, centre_extents, convex_distance, ego_coords
from navsim_lite.metrics.nc import STOPPED_TRACK_SPEED
from navsim_lite.scene.vehicle import PACIFICA
from navsim_lite.scoring import ScoringScene, score_plans, score_scenes, score_states
from navsim_lite.scoring.pack import ScenePack, scene_pack
from navsim_lite.scoring.scoring_scene import Observations
from navsim_lite.simulation import global_poses_to_reference, simulate

from .conftest import CASES_DIR


def _setup(load_case, name):
    case = load_case(name)
    scene = ScoringScene.from_case(case, name)
    plan = np.asarray(case["agent_trajectory"]["poses"], dtype=np.float64)
    reference = np.asarray(case["pdm_closed_trajectory"]["poses"], dtype=np.float64)
    return case, scene, plan, reference


def test_candidate_semantics_scores_each_plan_as_if_alone(load_case):
    _, scene, plan, reference = _setup(load_case, "s02_follow_lane_slower")
    faster = plan * np.array([2.5, 1.0, 1.0])  # a plan that out-progresses the reference
    alone = score_plans(scene, plan[None], 0.5, reference)
    together = score_plans(scene, np.stack([plan, faster, plan]), 0.5, reference)
    assert together.score[0] == alone.score[0] == together.score[2]
    batch = score_plans(scene, np.stack([plan, faster]), 0.5, reference, semantics="batch")
    assert together.progress_raw_m[1] > together.reference.progress_raw_m[0]
    assert batch.ego_progress[0] < together.ego_progress[0]  # normalised by the faster plan
    assert len(together.rows()) == 3 and set(together.rows()[0]) >= {"score", "ego_progress", "valid"}


def test_bad_plans_score_zero_with_reason_and_leave_the_others_alone(load_case):
    _, scene, plan, reference = _setup(load_case, "s01_follow_lane")
    plans = np.stack([plan, plan, plan])
    plans[1, 4, 2] = np.nan
    result = score_plans(scene, plans, 0.5, reference)
    clean = score_plans(scene, plan[None], 0.5, reference)
    assert result.valid.tolist() == [True, False, True]
    assert result.score[1] == 0.0 and "pose 4 heading is nan" in result.reason[1]
    assert result.score[0] == result.score[2] == clean.score[0] > 0.9
    assert result.explanations[1][0].metric == "valid"
    with pytest.raises(InputError):
        score_plans(scene, np.zeros((2, 8)), 0.5, reference)
    with pytest.raises(InputError, match="reference"):
        score_plans(scene, plans, 0.5, np.full((41, 3), np.inf))
    with pytest.raises(InputError, match="reference_poses_global"):
        score_plans(scene, plans, 0.5, None)


def test_explanations_name_the_object_and_the_corners(load_case):
    _, scene, plan, reference = _setup(load_case, "i10_cut_corner_off_road")
    result = score_plans(scene, plan[None], 0.5, reference)
    dac = next(e for e in result.explanations[0] if e.metric == "drivable_area_compliance")
    assert dac.corners and set(dac.corners) <= {"front_left", "rear_left", "rear_right", "front_right"}
    _, scene, plan, reference = _setup(load_case, "c07_cone_partial_overlap")
    result = score_plans(scene, plan[None], 0.5, reference)
    assert result.no_at_fault_collisions[0] == 0.5
    collision = next(e for e in result.explanations[0] if e.metric == "no_at_fault_collisions")
    assert collision.object_type == "TRAFFIC_CONE" and collision.collision_type and collision.step is not None
    assert any(e.metric == "time_to_collision_within_bound" for e in result.explanations[0])
    assert any(e.metric == "ego_progress" for e in result.explanations[0])


def test_rear_end_by_a_follower_is_not_at_fault(load_case):
    _, scene, plan, reference = _setup(load_case, "c06_rear_ended_while_moving")
    result = score_plans(scene, plan[None], 0.5, reference)
    assert result.no_at_fault_collisions[0] == 1.0


def test_score_states_batch_semantics_for_pdm_closed(load_case):
    _, scene, plan, reference = _setup(load_case, "s01_follow_lane")
    references = global_poses_to_reference(np.stack([reference, reference]), 0.1, scene.timestamp_us)
    initial = np.zeros(11)
    initial[:3], initial[3:5] = scene.ego_rear_axle, scene.ego_velocity
    states = simulate(initial, references)
    result = score_states(scene, states, semantics="batch")
    assert result.score.shape == (2,) and result.score[0] == result.score[1]
    with pytest.raises(InputError, match="semantics"):
        score_states(scene, states, semantics="best")


def test_score_scenes_equals_scoring_each_scene_alone(load_case):
    names = ["s01_follow_lane", "c13_lateral_contact_straddling", "t05_2hz_pedestrian_heading_wrap"]
    setups = [_setup(load_case, n) for n in names]
    batched = score_scenes([s[1] for s in setups], [s[2][None] for s in setups], [s[3] for s in setups])
    for (_, scene, plan, reference), result in zip(setups, batched, strict=True):
        alone = score_plans(scene, plan[None], 0.5, reference)
        assert result.score.tolist() == alone.score.tolist()
        assert np.array_equal(result.simulated_states, alone.simulated_states)
    # plans of different lengths (a short plan is held at its last pose) take the per-scene path
    mixed = score_scenes([s[1] for s in setups[:2]], [setups[0][2][None, :6], setups[1][2][None]],
                         [s[3] for s in setups[:2]])  # fmt: skip
    assert (
        mixed[0].score.tolist()
        == score_plans(setups[0][1], setups[0][2][None, :6], 0.5, setups[0][3]).score.tolist()
    )
    assert mixed[1].score.tolist() == batched[1].score.tolist()


def test_a_batch_of_scenes_with_different_object_counts_scores_every_field_as_each_alone(load_case):
    """The batch pack concatenates the scenes' objects unpadded (object_start offsets): a scene of many
    objects beside scenes of one or none must give each row exactly the fields it gets alone, the
    at-fault and TTC objects found by their place in their own scene."""
    names = [
        "c01_rear_end_slow_lead",
        "s01_follow_lane",
        "c13_lateral_contact_straddling",
        "c02_follow_slow_lead_safely",
    ]
    setups = [_setup(load_case, n) for n in names]
    counts = [len(s[1].observations.tokens) for s in setups]
    assert len(set(counts)) > 1  # ragged, so the offsets are exercised
    plans = [np.stack([plan, plan * np.array([1.4, 1.0, 1.0])]) for _, _, plan, _ in setups]
    batched = score_scenes([s[1] for s in setups], plans, [s[3] for s in setups])
    # the same scenes in the other order (fresh, so nothing is cached): each scene's objects at other offsets
    # of the batch's object arrays and corner store, each still read from its own scene's boxes
    fresh = [_setup(load_case, n) for n in reversed(names)]
    reordered = score_scenes([s[1] for s in fresh], plans[::-1], [s[3] for s in fresh])[::-1]
    for (_, scene, _, reference), plan, result, other in zip(setups, plans, batched, reordered, strict=True):
        alone = score_plans(ScoringScene.from_case(load_case(scene.name), scene.name), plan, 0.5, reference)
        for got in (result, other):
            for name, value in vars(alone).items():
                if isinstance(value, np.ndarray):
                    assert np.array_equal(getattr(got, name), value, equal_nan=value.dtype.kind == "f"), name
            assert got.clearance_object == alone.clearance_object
            assert repr(got.explanations) == repr(alone.explanations)
    assert any(e for r in batched for row in r.explanations for e in row)  # some contact is explained


def test_clearance_is_the_exact_closest_approach_over_the_horizon(load_case):
    _, scene, plan, reference = _setup(load_case, "c02_follow_slow_lead_safely")
    plans = np.stack([plan, plan, plan * np.array([1.0, 0.0, 0.0])])
    plans[1, 3, 0] = np.nan
    result = score_plans(scene, plans, 0.5, reference)
    # brute force: every step, every object present at it (the scorer's pack), with the numpy distance
    pack = scene_pack(scene)
    corners = ego_coords(result.simulated_states, PACIFICA)[:, :, :4]  # (P, T, 4, 2)
    steps = corners.shape[1]
    objects = pack.objects.at(*np.indices((len(pack.usable), steps)))  # (N, T, 4, 2): the scene's only
    objects = objects.transpose(1, 0, 2, 3)  # objects
    every = convex_distance(corners[:, :, None], objects[None])  # (P, T, N)
    every = np.where(pack.usable[:, :steps].T[None], every, np.inf)
    for row in (0, 2):
        assert result.clearance_m[row] == pytest.approx(every[row].min(), abs=1e-12)
        step, obj = np.unravel_index(np.argmin(every[row]), every[row].shape)
        token = str(pack.tokens[0][obj])
        assert result.clearance_object[row] == f"VEHICLE {token}" and result.clearance_s[row] == round(
            step * 0.1, 10
        )
        assert result.closest_approach(row) == (
            f"closest approach {every[row].min():.2f} m to VEHICLE {token} at {round(step * 0.1, 10):g} s"
        )
    assert 0.0 < result.clearance_m[0] < 5.0  # follows the slow lead at a distance
    assert np.isnan(result.clearance_m[1]) and result.closest_approach(1) is None  # the invalid plan
    assert score_plans(scene, plans, 0.5, reference, explain=False).clearance_m is None
    # scored in a batch with other scenes (padded objects), the same
    batched = score_scenes([scene, _setup(load_case, "s01_follow_lane")[1]], [plans, plan[None]],
                           [reference, _setup(load_case, "s01_follow_lane")[3]])  # fmt: skip
    np.testing.assert_array_equal(batched[0].clearance_m, result.clearance_m)
    assert batched[0].clearance_object == result.clearance_object


def test_the_pack_summarises_each_scenes_objects_and_makes_their_rows_from_its_boxes(load_case):
    """`ScenePack.build`'s one compiled pass over each scene's boxes (`object_summaries`) gives what the
    numpy definitions give, bit for bit: usable = present and not a red-light token (object-major), the
    centre extents the searches prune with, and the speed at the first sighting (of objects first seen
    late or never) that decides "stopped"; the object rows made from each scene's own boxes
    (`LazyObjects.rows_of`) hold its centres and half-diagonal radii (of sizes that change too) at every
    usable frame."""
    scenes = [_setup(load_case, n)[1] for n in ("c01_rear_end_slow_lead", "i05_cross_traffic_ttc")]
    scenes[1].observations.tokens[0] = "red_light_0"  # NAVSIM skips these
    scenes[1].observations.present[::3, -1] = False
    scenes[0].observations.present[:, 0] = False  # never seen: its frame-0 speed decides
    scenes[1].observations.present[:4, 0] = False  # first seen at frame 4, stopped before
    for scene in scenes:
        scene.observations.velocities[:] = 1.0
    scenes[0].observations.velocities[0, 0] = (0.03, 0.039)
    scenes[1].observations.velocities[:4, 0] = 0.0
    scenes[1].observations.velocities[4, 0] = (0.06, 0.01)
    scenes[0].observations.boxes[5:, 0, 3] += 0.5  # a size that changes (hypot is taken once per size)
    scenes[0].observations.boxes[9:, 0, 4] -= 0.25
    pack = ScenePack.build(scenes)
    boxes = np.concatenate([scene.observations.boxes.transpose(1, 0, 2) for scene in scenes])
    red = np.array([token.startswith("red_light") for scene in scenes for token in scene.observations.tokens])
    present = np.concatenate([scene.observations.present.T for scene in scenes])
    assert np.array_equal(pack.usable, present & ~red[:, None]) and pack.usable.flags.c_contiguous
    assert red.sum() == 1 and not present.all()
    centres, radius = boxes[..., :2], np.hypot(boxes[..., 3], boxes[..., 4]) / 2.0
    assert np.array_equal(pack.centre_extents, centre_extents(centres, radius, pack.usable))
    first_speed = np.concatenate([scene.observations.first_speed() for scene in scenes])
    assert np.array_equal(pack.stopped, ~pack.is_agent | (first_speed <= STOPPED_TRACK_SPEED))
    assert np.array_equal(first_speed <= STOPPED_TRACK_SPEED, [True, False])
    store = pack.objects
    assert not store.made[0] and store.rows_of(np.array([1])) == 0  # the first row
    rows = store.rows_of(np.arange(len(pack.usable)))  # the rest, each made once
    assert store.made[0] == len(pack.usable) and np.array_equal(np.sort(rows), np.arange(len(rows)))
    usable = pack.usable
    assert np.array_equal(store.centres[rows][usable], centres[usable])
    assert np.array_equal(store.radius[rows][usable], radius[usable])


def test_object_corners_computed_on_demand_score_as_all_computed_up_front(load_case, monkeypatch):
    """A pack makes object rows and corners only where a search reaches them (`LazyObjects`): every field
    and explanation equals scoring with every row made and every corner computed up front, for scenes
    with at-fault collisions and TTC events, scored the first time, again, and batched (where the rows
    are requested, not made in the search); scoring again makes nothing new."""
    names = ["c01_rear_end_slow_lead", "c07_cone_partial_overlap", "i05_cross_traffic_ttc",
             "i06_cross_traffic_collision", "c02_follow_slow_lead_safely"]  # fmt: skip

    def setup(name):  # the case with one more object, a copy of its first 500 m away: never reached
        case = _setup(load_case, name)
        obs = case[1].observations
        far = obs.boxes[:, :1].copy()
        far[..., 0] += 500.0
        case[1].observations = Observations(
            np.append(obs.tokens, "far"), np.append(obs.types, obs.types[0]), np.concatenate([obs.boxes, far], 1),
            np.concatenate([obs.velocities, obs.velocities[:, :1]], 1), np.concatenate([obs.present, obs.present[:, :1]], 1),
        )  # fmt: skip
        return case

    def score_all():
        setups = [setup(n) for n in names]
        plans = [np.stack([plan, plan * np.array([1.4, 1.0, 1.0])]) for _, _, plan, _ in setups]
        first = [score_plans(s[1], p, 0.5, s[3]) for s, p in zip(setups, plans, strict=True)]
        packs = [scene_pack(s[1]) for s in setups]
        computed = [(pack.objects.computed.copy(), pack.objects.row >= 0) for pack in packs]
        again = [score_plans(s[1], p, 0.5, s[3]) for s, p in zip(setups, plans, strict=True)]
        for (pairs, rows), pack in zip(computed, packs, strict=True):
            assert np.array_equal(pairs, pack.objects.computed) and np.array_equal(
                rows, pack.objects.row >= 0
            )
        fresh = [setup(n) for n in names]
        batched = score_scenes([s[1] for s in fresh], plans, [s[3] for s in fresh])
        return first + again + batched, computed

    lazy, computed = score_all()
    assert not any(pairs.all() for pairs, _ in computed) and all(pairs.any() for pairs, _ in computed)
    assert not any(rows[-1] for _, rows in computed)  # the far objects were never reached
    build = ScenePack.build.__func__

    def build_making_everything(cls, scenes):
        pack = build(cls, scenes)
        pack.objects.rows_of(np.arange(pack.num_objects))
        pack.objects.compute(*np.indices(pack.usable.shape).reshape(2, -1))
        return pack

    monkeypatch.setattr(ScenePack, "build", classmethod(build_making_everything))
    full, computed = score_all()
    assert all(pairs.all() and rows.all() for pairs, rows in computed)
    for a, b in zip(lazy, full, strict=True):
        for name, value in vars(b).items():
            if isinstance(value, np.ndarray):
                assert np.array_equal(getattr(a, name), value, equal_nan=value.dtype.kind == "f"), name
        assert a.clearance_object == b.clearance_object and repr(a.explanations) == repr(b.explanations)
    assert (np.array([r.no_at_fault_collisions for r in lazy]) < 1).any()
    assert (np.array([r.time_to_collision_within_bound for r in lazy]) < 1).any()


def test_vocabulary_with_everything_made_first_scores_as_plans_scored_a_few_at_a_time(load_case):
    """A search of many rows makes every object row and usable pair's corners first (`LazyObjects.read_by`,
    `MAKE_ALL_ROWS`); each plan scores as it does among a few, where the store makes only what is read."""
    _, scene, plan, reference = _setup(load_case, "i06_cross_traffic_collision")
    scale = np.linspace(0.2, 1.8, MAKE_ALL_ROWS + 6)[:, None, None]
    plans = plan[None] * np.concatenate([scale, np.ones_like(scale), np.ones_like(scale)], axis=2)
    whole = copy.deepcopy(scene)
    together = score_plans(whole, plans, 0.5, reference)
    made = scene_pack(whole).objects
    assert made.computed[made.usable].all() and (made.row >= 0).all()
    pack = scene_pack(scene)
    few = [score_plans(scene, plans[i : i + 7], 0.5, reference) for i in range(0, len(plans), 7)]
    assert not pack.objects.computed[pack.usable].all()  # few rows: only the pairs read were made
    for name in ("score", "no_at_fault_collisions", "time_to_collision_within_bound", "clearance_m"):
        expected = np.concatenate([getattr(result, name) for result in few])
        assert np.array_equal(getattr(together, name), expected, equal_nan=True), name
    assert repr(together.explanations) == repr([e for result in few for e in result.explanations])
    assert (together.no_at_fault_collisions < 1).any() and (together.no_at_fault_collisions == 1).any()


def test_v2_epdms_terms(load_case):
    _, scene, plan, reference = _setup(load_case, "s13_oncoming_lane_short")
    v1 = score_plans(scene, plan[None], 0.5, reference)
    v2 = score_plans(scene, plan[None], 0.5, reference, version="v2")
    assert v1.driving_direction_compliance[0] == 0.5  # weight 0 in v1.1 ...
    assert v2.epdms[0] <= 0.5 * v1.score[0] + 1e-9 or v2.epdms[0] <= 0.5  # ... a multiplier in v2
    assert np.isnan(v2.extended_comfort[0])  # no previous frame
    row = v2.rows()[0]
    assert {"traffic_light_compliance", "lane_keeping", "history_comfort", "extended_comfort"} <= set(row)
    scene.red_light_lane_ids = [frozenset(scene.map.ids)] * 41  # every lane red
    scene._scoring_pack = None
    red = score_plans(scene, plan[None], 0.5, reference, version="v2")
    assert red.traffic_light_compliance[0] == 0.0 and red.epdms[0] == 0.0


def test_scene_parsing_errors_name_file_and_field(load_case):
    case = load_case("s01_follow_lane")
    case["ego"]["rear_axle"] = [0.0, float("nan"), 0.0]
    with pytest.raises(InputError, match=r"bad\.json: ego\.rear_axle\[0, 1\]: non-finite value nan"):
        ScoringScene.from_case(case, "bad.json")
    case = load_case("s01_follow_lane")
    case["observations"] = case["observations"][:10]
    with pytest.raises(InputError, match="exactly 51 frames"):
        ScoringScene.from_case(case, "short.json")
    case = load_case("s01_follow_lane")
    case["format"] = "something-else"
    with pytest.raises(InputError, match="format"):
        ScoringScene.from_case(case, "x.json")


def test_score_cases_command(tmp_path, capsys):
    if not CASES_DIR.is_dir():
        pytest.skip(f"parity cases not found at {CASES_DIR}")
    out = tmp_path / "results.jsonl"
    files = [str(CASES_DIR / "c01_rear_end_slow_lead.json"), str(CASES_DIR / "t03_2hz_rear_end.json")]
    assert main(["score-cases", *files, "--out", str(out), "--check"]) == 0
    lines = [json.loads(line) for line in out.read_text().splitlines()]
    oracle = json.loads((CASES_DIR / "c01_rear_end_slow_lead.out.json").read_text())
    assert set(oracle["agent"]) == set(lines[0]["agent"])
    assert set(oracle["simulated_states"]) == set(lines[0]["simulated_states"])
    assert len(lines[1]["simulated_states"]["x"]) == 41
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps({"ego": {"rear_axle": [0, 0]}}))
    assert main(["score-cases", str(bad), "--out", str(tmp_path / "bad.jsonl")]) == 1
    assert "ego.rear_axle" in capsys.readouterr().err
    assert "error" in json.loads((tmp_path / "bad.jsonl").read_text())


def test_a_scene_scored_again_reuses_its_reference_states_only_for_the_same_reference(load_case):
    """A scene keeps the simulated states of the last PDM-Closed trajectory it was scored with: scored again
    with it, and after another trajectory, each result equals the fresh scene's field for field (the
    reference's states too), and another trajectory is simulated anew."""
    _, scene, plan, reference = _setup(load_case, "s02_follow_lane_slower")
    other = reference.copy()
    other[1:, :2] += np.linspace(0.0, 3.0, len(other) - 1)[:, None]  # the same start, drifting away
    plans = np.stack([plan, plan * np.array([1.5, 1.0, 1.0])])

    def fresh(trajectory):
        return score_plans(copy.deepcopy(scene), plans, 0.5, trajectory)

    expected = {id(reference): fresh(reference), id(other): fresh(other)}
    for trajectory in (reference, reference, other, reference):
        got = score_plans(scene, plans, 0.5, trajectory)
        want = expected[id(trajectory)]
        for result, wanted in ((got, want), (got.reference, want.reference)):
            assert np.array_equal(result.simulated_states, wanted.simulated_states)
            assert np.array_equal(result.score, wanted.score) and result.rows() == wanted.rows()
    assert not np.array_equal(
        expected[id(other)].reference.simulated_states, expected[id(reference)].reference.simulated_states
    )


def test_scenes_pickle_without_the_scorer_caches(load_case):
    import pickle

    _, scene, plan, reference = _setup(load_case, "i02_left_turn")
    before = score_plans(scene, plan[None], 0.5, reference).score
    restored = pickle.loads(pickle.dumps(scene))
    assert not hasattr(restored, "_scoring_pack") and restored.map._index is None
    assert score_plans(restored, plan[None], 0.5, reference).score.tolist() == before.tolist()


def test_the_scene_s_ego_box_is_the_one_scored(load_case):
    """Parity cases score NAVSIM's Pacifica; a scene that carries another box (a recorded car's) is
    scored with that box: a bus-wide ego on the same lane leaves the drivable area."""
    from dataclasses import replace

    _, scene, plan, reference = _setup(load_case, "s02_follow_lane_slower")
    assert scene.vehicle == PACIFICA
    assert score_plans(scene, plan[None], 0.5, reference).drivable_area_compliance[0] == 1.0
    wide = replace(scene, vehicle=replace(PACIFICA, width=8.0))
    assert score_plans(wide, plan[None], 0.5, reference).drivable_area_compliance[0] == 0.0
    with pytest.raises(InputError, match="different ego boxes"):
        score_scenes([scene, wide], [plan[None], plan[None]], [reference, reference])


def test_dac_corners_of_one_step_equal_the_dense_containment(load_case):
    """The DAC explanation's corner test (four points against the drivable polygons only) names the
    corners the dense containment of every point in every polygon does, at every step of every row."""
    from navsim_lite.metrics.ego_area import outside_corners
    from navsim_lite.metrics.pdms import MULTIPLIERS
    from navsim_lite.scoring.driver import scene_initial_state
    from navsim_lite.scoring.rows import ProposalRows
    from navsim_lite.simulation import plan_to_reference

    _, scene, plan, _ = _setup(load_case, "i10_cut_corner_off_road")
    plans = plan[None] * np.array(
        [[[1.0, 1.0, 1.0]], [[1.0, 3.0, 1.0]], [[1.0, -2.0, 1.0]], [[0.5, 1.0, 1.0]]]
    )
    references = plan_to_reference(scene.ego_rear_axle, plans, 0.5, scene.timestamp_us)
    states = simulate(scene_initial_state(scene), references)
    num = len(states)
    rows = ProposalRows(
        scene_pack(scene), states, np.zeros(num, dtype=np.int64), np.array([0]), np.ones(num, dtype=bool),
        "v1", "batch", MULTIPLIERS, scene.vehicle, None, True, 0.1,
    )  # fmt: skip
    dense = outside_corners(rows.in_polygons, rows.pack.is_drivable[rows.row_scene])
    one_step = np.array(
        [[rows.corners_off_drivable(r, t) for t in range(states.shape[1])] for r in range(num)]
    )
    assert np.array_equal(one_step, dense)
    assert dense.any() and not dense.all()  # some corners off the road, most on it
