"""EPDMS (NAVSIM v2): NC * DAC * DDC * TLC * (5 EP + 5 TTC + 2 LK + 2 HC + 2 EC) / 16, with EC's weight
dropped where EC is NaN, and the human penalty filter (pdm-score.md §3.10)."""

from __future__ import annotations

import numpy as np

# NAVSIM v2's result columns, in its order (the score, EPDMS, follows them as ``score``)
COLUMNS = (
    "no_at_fault_collisions",
    "drivable_area_compliance",
    "driving_direction_compliance",
    "traffic_light_compliance",
    "ego_progress",
    "time_to_collision_within_bound",
    "lane_keeping",
    "history_comfort",
    "extended_comfort",
)
MULTIPLIERS = ("no_at_fault_collisions", "drivable_area_compliance", "driving_direction_compliance",
               "traffic_light_compliance")  # fmt: skip
WEIGHTS = {
    "ego_progress": 5.0,
    "time_to_collision_within_bound": 5.0,
    "lane_keeping": 2.0,
    "history_comfort": 2.0,
    "extended_comfort": 2.0,
}


def human_penalty_filter(columns: dict[str, np.ndarray], human: dict[str, float]) -> dict[str, np.ndarray]:
    """Where the human log scores exactly 0 on a sub-metric, the agent's value becomes 1 (0.5 is kept)."""
    filtered = dict(columns)
    for name, value in human.items():
        if name in filtered and value == 0.0:
            filtered[name] = np.ones_like(filtered[name])
    return filtered


def epdms(columns: dict[str, np.ndarray]) -> np.ndarray:
    """``(P,)`` EPDMS from the metric columns ``(P,)`` named as in `MULTIPLIERS` and `WEIGHTS`."""
    product = np.ones_like(columns["no_at_fault_collisions"])
    for name in MULTIPLIERS:
        product = product * columns[name]
    total = np.zeros_like(product)
    weight = np.zeros_like(product)
    for name, w in WEIGHTS.items():
        value = columns[name]
        known = ~np.isnan(value)
        total = total + np.where(known, w * np.nan_to_num(value), 0.0)
        weight = weight + np.where(known, w, 0.0)
    return product * total / weight
