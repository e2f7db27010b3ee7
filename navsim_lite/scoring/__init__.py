"""Scoring simulated plans against scenes (pdm-score.md §3).

- `scoring_scene`: what the scorer needs of one scene (`ScoringScene`) and how it is built from a log;
- `pack`: scenes packed into padded arrays, once per scene; `rows`: the proposals and the ego geometry
  the metrics share;
- `driver`: simulate, evaluate the metrics of the score formula (`navsim_lite.metrics.pdms` /
  `epdms`) in order, aggregate (`score_plans`, `score_scenes`, `score_states`);
- `results`: `ScoreResult` and NAVSIM's result columns; `cases`: the parity case format (`score-cases`).
"""

from navsim_lite.scoring.cases import PARITY_TOLERANCES, case_deltas, case_from_scene, score_case
from navsim_lite.scoring.driver import score_plans, score_scenes, score_states
from navsim_lite.scoring.results import V1_COLUMNS, V2_COLUMNS, Explanation, ScoreResult
from navsim_lite.scoring.scoring_scene import ScoringScene

__all__ = [
    "V1_COLUMNS",
    "V2_COLUMNS",
    "Explanation",
    "ScoreResult",
    "ScoringScene",
    "PARITY_TOLERANCES",
    "case_deltas",
    "case_from_scene",
    "score_case",
    "score_plans",
    "score_scenes",
    "score_states",
]
