"""Each metric on hand-built arrays, including the edges of the issue: a stopped ego, a rear-end, a static
object (0.5), an object at t = 0, thresholds, NaN angles."""

import numpy as np
import pytest

from navsim_lite.metrics import comfort, ddc, ec, ep, epdms, hc, lk, nc, pdms, tlc, ttc
from navsim_lite.metrics.dac import drivable_area_compliance
from navsim_lite.metrics.ego_area import MULTIPLE_LANES, NON_DRIVABLE_AREA, ONCOMING_TRAFFIC, ego_area_flags
from navsim_lite.simulation.state import NUM_STATES, StateIndex

CT = nc.CollisionType


def test_collision_classification_order():
    kinds = nc.classify_collisions(
        ego_speed=np.array([0.0, 5.0, 5.0, 5.0, 5.0, 5.0]),
        track_stopped=np.array([True, True, False, False, False, False]),
        relative_angle=np.array([0.0, 0.0, np.pi, 0.1, 1.2, np.nan]),
        front_bumper_contact=np.array([True, True, True, True, False, False]),
    )
    assert kinds.tolist() == [CT.STOPPED_EGO_COLLISION, CT.STOPPED_TRACK_COLLISION, CT.ACTIVE_REAR_COLLISION,
                              CT.ACTIVE_FRONT_COLLISION, CT.ACTIVE_LATERAL_COLLISION,
                              CT.ACTIVE_LATERAL_COLLISION]  # fmt: skip


@pytest.mark.parametrize("conditions", range(16))
def test_collision_classification_takes_the_first_check_that_holds(conditions):
    stopped_ego, stopped_track, behind, front = (bool(conditions >> bit & 1) for bit in range(4))
    kinds = nc.classify_collisions(
        np.array([0.0 if stopped_ego else 5.0]), np.array([stopped_track]),
        np.array([np.pi if behind else 0.5]), np.array([front]),
    )  # fmt: skip
    order = [(stopped_ego, CT.STOPPED_EGO_COLLISION), (stopped_track, CT.STOPPED_TRACK_COLLISION),
             (behind, CT.ACTIVE_REAR_COLLISION), (front, CT.ACTIVE_FRONT_COLLISION)]  # fmt: skip
    assert kinds.tolist() == [next((kind for holds, kind in order if holds), CT.ACTIVE_LATERAL_COLLISION)]


def test_at_fault_rules():
    kinds = np.array([CT.STOPPED_EGO_COLLISION, CT.ACTIVE_REAR_COLLISION, CT.ACTIVE_FRONT_COLLISION,
                      CT.STOPPED_TRACK_COLLISION, CT.ACTIVE_LATERAL_COLLISION, CT.ACTIVE_LATERAL_COLLISION])  # fmt: skip
    straddling = np.array([True, True, False, False, False, True])
    assert nc.at_fault(kinds, straddling).tolist() == [False, False, True, True, False, True]


def test_nc_counts_only_first_contacts_and_scores_static_objects_half():
    # One first contact per (proposal, object) (they come from `boxes.first_box_contacts`, tested in
    # test_fast_paths). Proposal 0 hits a vehicle at t = 0, at fault -> NC 0; proposal 1 a cone -> 0.5;
    # proposal 2's first contact is not at fault (e.g. rear-ended) -> ignored for ever; proposal 3 meets a
    # vehicle at t = 6 and a cone at t = 4, both at fault: the vehicle's 0 wins, the cone's step is the
    # first; proposal 4 has no contact.
    proposal, step = np.array([0, 1, 2, 3, 3]), np.array([0, 2, 1, 6, 4])
    at_fault = np.array([True, True, False, True, True])
    is_agent = np.array([True, False, True, True, False])
    scores, steps = nc.no_at_fault_collisions(5, proposal, step, at_fault, is_agent)
    assert scores.tolist() == [0.0, 0.5, 1.0, 0.0, 1.0]
    assert steps.tolist() == [0.0, 2.0, np.inf, 4.0, np.inf]


def test_ttc_violation_and_first_event_steps():
    first = np.array([[1 * 4 + 2, 2 * 4]])  # first events (step * 4 + projection) of two objects
    # NaN (dot product rounded past 1) is neither ahead nor behind: no violation in a single lane, a
    # violation while straddling lanes / off-road / in an intersection (it is "not behind").
    angles = np.array([0.2, np.nan, np.nan, 2.0, 3.0])
    risky = np.array([False, False, True, True, True])
    assert ttc.is_violation(angles, risky).tolist() == [True, False, True, True, False]
    step = first // 4
    scores, steps = ttc.time_to_collision_within_bound(2, np.array([0, 0]), step[0], np.array([False, True]))
    assert scores.tolist() == [0.0, 1.0] and steps.tolist() == [2.0, np.inf]


def test_ego_area_flags():
    # K = 3 polygons: lane A, lane B (on route), roadblock; one step, 5 points (4 corners + centre).
    in_polygons = np.zeros((1, 3, 5, 3), dtype=bool)
    in_polygons[0, 0, :, 2] = True  # all in the roadblock
    in_polygons[0, 0, [0, 3, 4], 1] = True  # front corners and centre in lane B
    in_polygons[0, 0, [1, 2], 0] = True  # rear corners in lane A -> straddling
    in_polygons[0, 1, :, 1] = True  # step 1: wholly in lane B, but FL outside the roadblock
    in_polygons[0, 1, 1:, 2] = True
    in_polygons[0, 2, :4, 0] = True  # step 2: in lane A (off route), centre in nothing
    in_polygons[0, 2, :, 2] = True
    flags = ego_area_flags(
        in_polygons, np.array([1, 1, 0], bool), np.array([0, 0, 1], bool), np.array([0, 1, 0], bool)
    )
    assert flags[0, :, MULTIPLE_LANES].tolist() == [True, False, False]
    assert flags[0, :, NON_DRIVABLE_AREA].tolist() == [False, True, False]
    assert flags[0, :, ONCOMING_TRAFFIC].tolist() == [False, False, True]
    assert drivable_area_compliance(flags).tolist() == [0.0]


def test_ddc_window_and_thresholds():
    centres = np.zeros((3, 41, 2))
    centres[:, :, 0] = np.arange(41) * 0.5  # 0.5 m per step -> the 11-sample window holds 5.5 m
    areas = np.zeros((3, 41, 3), dtype=bool)
    areas[1, 10:14, ONCOMING_TRAFFIC] = True  # 4 steps: 2.0 m -> 0.5 (not < 2)
    areas[2, 5:30, ONCOMING_TRAFFIC] = True  # 5.5 m within 1 s -> 0.5; never 6 m
    windows = ddc.oncoming_progress_windows(centres, areas)
    assert np.isclose(windows[2].max(), 5.5)
    assert ddc.driving_direction_compliance(windows).tolist() == [1.0, 0.5, 0.5]
    assert ddc.driving_direction_compliance(np.array([[6.0], [1.99]])).tolist() == [0.0, 1.0]


def test_ego_progress_normalisation():
    progress = np.array([20.0, 10.0, 30.0])
    multiplier = np.array([1.0, 0.5, 0.0])
    normaliser = ep.normalisers(progress * multiplier, "candidate")
    assert ep.ego_progress_v1(progress, multiplier, normaliser).tolist() == [1.0, 0.25, 0.0]
    batch = ep.normalisers(progress * multiplier, "batch")
    assert batch.tolist() == [20.0, 20.0, 20.0]
    small = np.array([4.0, 3.0])
    assert ep.ego_progress_v1(small, np.array([1.0, 0.0]), ep.normalisers(small, "batch")).tolist() == [
        1.0,
        0.0,
    ]
    assert ep.ego_progress_v2(np.array([30.0, 10.0]), np.array([20.0, 20.0])).tolist() == [1.0, 0.5]
    assert ep.raw_progress(np.array([5.0]), np.array([2.0])).tolist() == [0.0]  # a U-turn earns nothing


def _states(ax: np.ndarray, yaw: np.ndarray | None = None) -> np.ndarray:
    states = np.zeros((len(ax), 41, NUM_STATES))
    states[..., StateIndex.ACCELERATION_X] = ax
    if yaw is not None:
        states[..., StateIndex.HEADING] = yaw
    return states


def test_comfort_bounds():
    t = np.arange(41) * 0.1
    ax = np.stack([np.full(41, 1.0), np.full(41, -5.0), np.zeros(41)])
    yaw = np.stack([np.zeros(41), np.zeros(41), 1.0 * t])  # 1 rad/s > 0.95
    checks = comfort.comfort_checks(_states(ax, yaw))
    assert comfort.comfort(checks).tolist() == [1.0, 0.0, 0.0]
    assert not checks[1, comfort.COMFORT_CHECKS.index("lon_acceleration")]
    assert checks[2].tolist() == [True, True, True, True, True, False]
    # A heading wrapping at +-pi is unwrapped before differentiating: no yaw-rate spike.
    yaw = np.angle(np.exp(1j * (np.pi - 0.2 + 0.01 * np.arange(41))))
    assert comfort.comfort_checks(_states(np.zeros((1, 41)), yaw[None]))[0].all()


def test_lane_keeping_needs_two_seconds_and_intersections_do_not_reset():
    distance = np.zeros((3, 41))
    distance[0, :19] = 1.0  # 1.9 s
    distance[1, :25] = 1.0
    distance[2, :24] = 1.0
    skip = np.zeros((3, 41), dtype=bool)
    skip[2, 5:10] = True  # skipped steps pause the count: 19 counted deviating steps
    scores, steps = lk.lane_keeping(distance, skip)
    assert scores.tolist() == [1.0, 0.0, 1.0]
    assert steps[1] == 19


def test_traffic_light_compliance():
    contact = np.zeros((2, 41), dtype=bool)
    contact[1, 7] = True
    scores, steps = tlc.traffic_light_compliance(contact)
    assert scores.tolist() == [1.0, 0.0] and steps.tolist() == [np.inf, 7.0]


def test_pdms_and_epdms_aggregation():
    v1 = {name: np.array([1.0]) for name in pdms.MULTIPLIERS + tuple(pdms.WEIGHTS)}
    v1["ego_progress"], v1["driving_direction_compliance"] = np.array([0.5]), np.array([0.0])
    assert pdms.pdm_score(v1)[0] == pytest.approx((5 * 0.5 + 5 + 2) / 12)
    columns = {name: np.array([1.0, 1.0]) for name in epdms.MULTIPLIERS + tuple(epdms.WEIGHTS)}
    columns["ego_progress"] = np.array([0.5, 0.5])
    columns["extended_comfort"] = np.array([0.0, np.nan])
    assert epdms.epdms(columns).tolist() == pytest.approx([(2.5 + 5 + 2 + 2) / 16, (2.5 + 5 + 2 + 2) / 14])
    filtered = epdms.human_penalty_filter(columns, {"extended_comfort": 0.0, "ego_progress": 0.5})
    assert filtered["extended_comfort"].tolist() == [1.0, 1.0]
    assert filtered["ego_progress"].tolist() == [0.5, 0.5]


def test_history_and_extended_comfort():
    states = _states(np.zeros((2, 41)))
    assert hc.history_comfort(states, None, 1.461)[0].tolist() == [1.0, 1.0]
    history = np.zeros((14, NUM_STATES))
    history[:, StateIndex.ACCELERATION_X] = -8.0  # a hard logged brake just before t0
    assert hc.history_comfort(states, history, 1.461)[0].tolist() == [0.0, 0.0]
    assert np.isnan(ec.extended_comfort(states, None)).all()
    assert ec.extended_comfort(states, states).tolist() == [1.0, 1.0]
    turning = states.copy()
    turning[..., StateIndex.HEADING] = 0.5 * np.arange(41) * 0.1
    assert ec.extended_comfort(turning, states).tolist() == [0.0, 0.0]
