"""EPDMS (NAVSIM v2): NC * DAC * DDC * TLC * (5 EP + 5 TTC + 2 LK + 2 HC + 2 EC) / 16, with EC's weight
dropped where EC is NaN, and the human penalty filter (pdm-score.md §3.10); and its list of metrics.

`METRICS` is evaluated in order, as `navsim_lite.metrics.pdms.METRICS` (comfort is computed and reported
but is not part of EPDMS).
"""

from __future__ import annotations

import numpy as np

from navsim_lite.metrics import comfort, dac, ddc, ec, ep, hc, lk, nc, tlc, ttc

METRICS = (nc, dac, ddc, ttc, tlc, lk, hc, ec, ep, comfort)
MULTIPLIERS = (nc.NAME, dac.NAME, ddc.NAME, tlc.NAME)
WEIGHTS = {ep.NAME: 5.0, ttc.NAME: 5.0, lk.NAME: 2.0, hc.NAME: 2.0, ec.NAME: 2.0}
# NAVSIM v2's result columns, in its order (the score, EPDMS, follows them as ``score``)
COLUMNS = (nc.NAME, dac.NAME, ddc.NAME, tlc.NAME, ep.NAME, ttc.NAME, lk.NAME, hc.NAME, ec.NAME)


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


def aggregate(columns: dict[str, np.ndarray], human: dict[str, float] | None = None):
    """The columns as scored (with the human filter applied to the score's terms when ``human`` is given)
    and the EPDMS ``(P,)``."""
    if human is not None:
        terms = {name: columns[name] for name in (*MULTIPLIERS, *WEIGHTS)}
        columns = {**columns, **human_penalty_filter(terms, human)}
    return columns, epdms(columns)
