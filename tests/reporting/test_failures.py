"""`report failures`: sub-scores below 1 grouped by the reason in their explanation, per source."""

from __future__ import annotations

from navsim_lite.cli import main
from navsim_lite.evaluation.results import SUB_SCORES, atomic_write_text, scores_csv
from navsim_lite.leaderboard.failures import failure_breakdown, reason_of, render_breakdown, source_of

PERFECT = dict.fromkeys(SUB_SCORES, 1.0)


def _row(token: str, explanation: str = "", **scores: float) -> dict:
    return {"token": token, "valid": True, **PERFECT, **scores, "score": 1.0, "explanation": explanation}


ROWS = [
    _row(
        "USA_Lanker-2_1_T-1-ego12.0015",
        "no_at_fault_collisions: at-fault ACTIVE_FRONT_COLLISION with VEHICLE cr-7 at 1.3 s"
        " | ego_progress: ego progress is 0 because a multiplier (NC/DAC) failed",
        no_at_fault_collisions=0.0,
        ego_progress=0.0,
    ),
    _row(
        "USA_Lanker-2_1_T-1-ego40.0020",
        "no_at_fault_collisions: at-fault ACTIVE_FRONT_COLLISION with VEHICLE cr-91 at 3.0 s",
        no_at_fault_collisions=0.0,
    ),
    _row(
        "USA_Lanker-2_1_T-1-ego40.0025", "ego_progress: progress 3.00 m of the best 4.00 m", ego_progress=0.75
    ),
    _row("nuscenes-scene-0061.0015", "", comfort=0.0),  # a failure without explanation still counts
    _row("nuscenes-scene-0061.0020"),
    {"token": "nuscenes-scene-0061.0025", "valid": False, "score": None, "error": "agent failed"},
]


def test_reason_drops_numbers_and_object_ids_but_keeps_the_kind():
    assert reason_of("at-fault STOPPED_TRACK_COLLISION with TRAFFIC_CONE 4e1a9f at 2.5 s") == (
        "at-fault STOPPED_TRACK_COLLISION with TRAFFIC_CONE at # s"
    )
    assert reason_of("VEHICLE cr-2732 within 0.9 s of the ego projected from 3.8 s") == (
        "VEHICLE within # s of the ego projected from # s"
    )


def test_source_groups_the_egos_of_one_recording():
    assert source_of("USA_Lanker-2_1_T-1-ego12.0015") == "USA_Lanker-2_1_T-1"
    assert source_of("nuscenes-scene-0061.0015") == "nuscenes-scene-0061"


def test_breakdown_counts_tokens_per_reason_and_per_source():
    breakdown = failure_breakdown(ROWS)
    assert breakdown.tokens == 5  # the invalid row is not scored
    collision = ("no_at_fault_collisions", "at-fault ACTIVE_FRONT_COLLISION with VEHICLE at # s")
    assert breakdown.reasons[collision] == 2
    assert breakdown.reasons[("ego_progress", "progress # m of the best # m")] == 1
    assert breakdown.reason_score_sums[("ego_progress", "progress # m of the best # m")] == 0.75
    assert breakdown.reasons[("comfort", "(no explanation)")] == 1
    assert breakdown.by_source["USA_Lanker-2_1_T-1"]["no_at_fault_collisions"] == 2
    assert breakdown.by_source["nuscenes-scene-0061"]["comfort"] == 1
    assert breakdown.source_tokens["nuscenes-scene-0061"] == 2
    text = render_breakdown(breakdown)
    assert (
        "| no_at_fault_collisions | at-fault ACTIVE_FRONT_COLLISION with VEHICLE at # s | 2 | 40.0 | 0.00 |"
        in text
    )
    assert "| USA_Lanker-2_1_T-1 | 3 | 2 | 0 | 0 | 0 | 2 | 0 |" in text


def test_cli_prints_the_breakdown_of_a_run_folder(tmp_path, capsys):
    atomic_write_text(tmp_path / "scores.csv", scores_csv(ROWS))
    assert main(["report", "failures", str(tmp_path)]) == 0
    output = capsys.readouterr().out
    assert "5 tokens" in output and "ACTIVE_FRONT_COLLISION" in output
