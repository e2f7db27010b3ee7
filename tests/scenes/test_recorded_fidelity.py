"""Fidelity rules of the real-data importers: NGSIM position smoothing (zero phase, physical
accelerations), and the human's stops that the recording does not explain (no traffic-light states),
which PDM-Closed treats as stop lines."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest

from navsim_lite.planning.forecasts import UNEXPLAINED_STOPS, recorded_stop_boxes
from navsim_lite.scene import PACIFICA, EgoStates, Tracks
from navsim_lite.scenes.importers import import_file
from navsim_lite.scenes.importers.convert import (
    LEAD_GAP,
    MIN_STOP_TICKS,
    STOP_LINE_CLEARANCE,
    STOP_LINE_WIDTH,
    motion_from_positions,
    smooth_positions,
    unexplained_stops,
)

MAX_ACCELERATION = 8.0  # m/s^2: beyond any car's braking on a dry road
MAX_JERK = 15.0  # m/s^3: well above what comfortable and even hard manoeuvres need (a few m/s^3)


def test_smoothing_keeps_uniform_motion_exactly_and_has_no_lag():
    t = np.arange(70) * 0.1
    line = np.stack([3.0 + 8.0 * t, -1.0 + 0.5 * t], axis=1)
    np.testing.assert_allclose(smooth_positions(line), line, atol=1e-9)  # ends too: reflection padding
    braking = np.stack([10.0 * t - 1.5 * t**2, np.zeros_like(t)], axis=1)
    smoothed = smooth_positions(braking)
    # a symmetric kernel only blurs curvature: for constant braking (3 m/s^2) a constant offset of
    # under half a metre, the same at every tick, so the speed is not delayed (a causal filter's is)
    offset = smoothed[15:-15, 0] - braking[15:-15, 0]  # beyond the padding's reach
    assert np.ptp(offset) < 1e-6 and np.abs(offset).max() < 0.5


def test_smoothed_noisy_track_has_physical_acceleration_and_jerk():
    rng = np.random.default_rng(0)
    t = np.arange(90) * 0.1
    true = np.stack([12.0 * t - 0.5 * t**2, 0.2 * t], axis=1)
    noisy = true + rng.normal(0.0, 0.2, true.shape)  # NGSIM-like decimetre jitter
    raw = motion_from_positions(noisy, np.zeros(len(t)), trust_heading=False)
    smooth = motion_from_positions(smooth_positions(noisy), np.zeros(len(t)), trust_heading=False)
    raw_peak = np.linalg.norm(raw.acceleration, axis=1).max()
    peak = np.linalg.norm(smooth.acceleration, axis=1).max()
    jerk = np.abs(np.gradient(smooth.acceleration[:, 0], 0.1)).max()
    assert peak < MAX_ACCELERATION < raw_peak  # the raw derivatives are not physical, the smoothed are
    assert jerk < MAX_JERK
    speed = np.linalg.norm(smooth.velocity, axis=1)
    assert np.abs(speed[10:-10] - np.hypot(12.0 - t[10:-10], 0.2)).max() < 0.5


def test_ngsim_egos_have_physical_acceleration_and_jerk(shared_dir):
    path = shared_dir / "data" / "commonroad" / "USA_Peach-4_1_T-1.xml"
    if not path.is_file():
        pytest.skip(f"real data file {path} not found")
    for item in import_file("commonroad", path):
        ego = item.log.ego
        assert np.hypot(ego.ax, ego.ay).max() < MAX_ACCELERATION, item.log.name
        assert np.abs(np.gradient(ego.ax, 0.1)).max() < MAX_JERK, item.log.name


def _stopping_ego(ticks: int = 80, stop_at: int = 30) -> EgoStates:
    """Drives along +x at 5 m/s, stands still from ``stop_at`` on."""
    speed = np.where(np.arange(ticks) < stop_at, 5.0, 0.0)
    x = np.concatenate([[0.0], np.cumsum(speed[:-1] * 0.1)])
    zeros = np.zeros(ticks)
    return EgoStates(x, zeros, zeros, speed, zeros, zeros, zeros, zeros, zeros)


def _car_at(ticks: int, x: float, y: float = 0.0) -> Tracks:
    full = np.ones((ticks, 1))
    return Tracks(
        tokens=np.array(["car"]),
        types=np.array([1], dtype=np.int8),
        x=full * x,
        y=full * y,
        heading=full * 0.0,
        vx=full * 0.0,
        vy=full * 0.0,
        length=full * 4.5,
        width=full * 1.9,
        height=full * 1.5,
        valid=np.ones((ticks, 1), dtype=bool),
    )


def test_a_stop_with_nothing_ahead_is_a_stop_line_ahead_of_the_bumper():
    ego = _stopping_ego()
    [stop] = unexplained_stops(ego, PACIFICA, Tracks.empty(80))
    assert (stop["start_tick"], stop["end_tick"]) == (30, 80)
    x, y, heading, depth, width = stop["box"]
    bumper = ego.x[30] + PACIFICA.front_length
    assert x - depth / 2 == pytest.approx(bumper + STOP_LINE_CLEARANCE) and y == 0.0 and heading == 0.0
    assert width == STOP_LINE_WIDTH


def test_a_stop_behind_a_recorded_car_or_a_short_dip_is_not_a_stop_line():
    ego = _stopping_ego()
    bumper = ego.x[30] + PACIFICA.front_length
    queue = _car_at(80, bumper + LEAD_GAP - 1.0 + 2.25)  # its rear 7 m ahead: the ego queues behind it
    assert unexplained_stops(ego, PACIFICA, queue) == []
    leaving = _car_at(80, bumper + 3.0)
    leaving.valid[45:] = False  # the car ahead drives off at 4.5 s; the human waits on (a red light)
    assert len(unexplained_stops(ego, PACIFICA, leaving)) == 1
    beside = _car_at(80, bumper + 3.0, y=3.5)  # in the next lane: explains nothing
    assert len(unexplained_stops(ego, PACIFICA, beside)) == 1
    short = _stopping_ego(ticks=30 + MIN_STOP_TICKS - 1, stop_at=30)
    assert unexplained_stops(short, PACIFICA, Tracks.empty(len(short.x))) == []


def _scene(current_tick: int, stops, pose=(0.0, 0.0, 0.0), window_start: int | None = None):
    start = current_tick - 15 if window_start is None else window_start
    return SimpleNamespace(
        metadata=SimpleNamespace(extra={UNEXPLAINED_STOPS: stops} if stops is not None else {}),
        current_tick=current_tick,
        window_start=start,
        timestamps_us=np.zeros(66),
        current_pose=np.array(pose),
        vehicle=PACIFICA,
    )


def test_pdm_closed_sees_the_stops_that_are_ahead_in_time_and_space():
    line = {"start_tick": 60, "end_tick": 90, "box": [20.0, 0.0, 0.0, 0.5, 3.0]}
    assert len(recorded_stop_boxes(_scene(30, [line]))) == 1  # begins within the window's future
    assert len(recorded_stop_boxes(_scene(70, [line]))) == 1  # the human is waiting there now
    assert len(recorded_stop_boxes(_scene(90, [line]))) == 0  # the human has left
    assert len(recorded_stop_boxes(_scene(30, [line], window_start=-60))) == 0  # starts after the window
    assert len(recorded_stop_boxes(_scene(70, [line], pose=(17.0, 0.0, 0.0)))) == 0  # the ego stands on it
    assert len(recorded_stop_boxes(_scene(30, None))) == 0  # synthetic and parity logs have none


def _joint_xml(gap: float, xs=None) -> str:
    """Two lanelets in sequence, the second starting ``gap`` metres after the first ends (0: they share
    the joint edge, as every joint of the NGSIM maps does), and a car driving along them (at 8 m/s from
    x = 10 m unless its positions ``xs`` are given)."""
    xs = 10 + 0.8 * np.arange(80) if xs is None else xs

    def bound(y, x0, x1):
        return "".join(f"<point><x>{x}</x><y>{y}</y></point>" for x in (x0, (x0 + x1) / 2, x1))

    def lanelet(lid, x0, x1, link):
        return (
            f'<lanelet id="{lid}"><leftBound>{bound(3.2, x0, x1)}</leftBound>'
            f"<rightBound>{bound(0.0, x0, x1)}</rightBound>{link}</lanelet>"
        )

    states = "".join(
        f"<state><position><point><x>{xs[i]:.3f}</x><y>1.6</y></point></position>"
        f"<orientation><exact>0.0</exact></orientation><time><exact>{i}</exact></time></state>"
        for i in range(1, len(xs))
    )
    return (
        '<?xml version="1.0" encoding="utf-8"?><commonRoad benchmarkID="TEST_Joint-1_1_T-1" '
        'commonRoadVersion="2018b" timeStepSize="0.1" source="test">'
        + lanelet(1, 0.0, 40.0, '<successor ref="2"/>')
        + lanelet(2, 40.0 + gap, 120.0, '<predecessor ref="1"/>')
        + '<obstacle id="10"><role>dynamic</role><type>car</type><shape><rectangle><length>4.5</length>'
        f"<width>1.8</width></rectangle></shape><initialState><position><point><x>{xs[0]}</x><y>1.6</y></point>"
        "</position><orientation><exact>0.0</exact></orientation><time><exact>0</exact></time></initialState>"
        f"<trajectory>{states}</trajectory></obstacle></commonRoad>"
    )


@pytest.mark.parametrize(("gap", "expected_dac"), [(0.0, 1.0), (0.3, 0.0)])
def test_a_lanelet_joint_is_drivable_and_a_gap_at_it_is_not_hidden(tmp_path, gap, expected_dac):
    """The human drives across the joint of two lanelets at x = 40 m. Where they share the joint edge
    the union has no crack there (the scorer's DAC passes); a real gap in the map stays a gap (the import
    does not widen the drivable area to cover it)."""
    from navsim_lite.cache.scene import scoring_scene_from_scene
    from navsim_lite.scene import Scene
    from navsim_lite.scoring import score_plans

    path = tmp_path / "joint.xml"
    path.write_text(_joint_xml(gap))
    [item] = import_file("commonroad", path)
    crossing = next(t for t in item.log.tokens() if 15 < int(t.rsplit(".", 1)[1]) < 30)
    scene = Scene.from_log(item.log, crossing)
    scoring_scene = scoring_scene_from_scene(scene)
    plan = scene.future_trajectory(8, 0.5)
    result = score_plans(scoring_scene, plan[None], 0.5, semantics="batch")
    assert result.drivable_area_compliance[0] == expected_dac


def test_the_reference_stops_where_the_human_waits_but_an_agent_does_not_see_it(tmp_path):
    """A car brakes from 8 m/s to a stop on an empty road and waits (a red light NGSIM does not record):
    the metric cache's PDM-Closed reference stops at its stop line, the PDM-Closed agent drives on."""
    from navsim_lite.planning.pdm_closed import plan_scene
    from navsim_lite.scene import Scene

    t = np.arange(100) * 0.1
    braking = np.clip(t - 2.0, 0.0, 4.0)  # 2 s at 8 m/s, then 4 s at -2 m/s^2, then standing
    xs = 10 + 8.0 * np.minimum(t, 2.0) + 8.0 * braking - braking**2  # stands at x = 42 m from 6 s
    path = tmp_path / "stop.xml"
    path.write_text(_joint_xml(0.0, xs))
    [item] = import_file("commonroad", path)
    [stop] = item.log.metadata.extra[UNEXPLAINED_STOPS]
    scene = Scene.from_log(item.log, f"{item.log.name}.0020")  # 2 s in: about to brake
    line_x = stop["box"][0] - stop["box"][3] / 2
    front = item.log.vehicle.front_length
    reference = plan_scene(scene, recorded_stops=True).trajectory
    assert reference[:, 0].max() + front < line_x  # stays behind the line for the whole horizon
    agent = plan_scene(scene).trajectory
    assert agent[:, 0].max() + front > line_x + 5.0
