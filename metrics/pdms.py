"""PDMS (NAVSIM v1.1): NC * DAC * (5 TTC + 5 EP + 2 C) / 12 (pdm-score.md §3.10), and its list of metrics.

`METRICS` is the list the scoring driver evaluates, in order (each a module with ``NAME`` and
``evaluate``, see `navsim_lite.metrics.base`): the multipliers before EP, which they mask, and the
explanations of a proposal come in this order. Adding a metric is adding its module here; it enters the
score once its name is in `MULTIPLIERS` or `WEIGHTS`.
"""

from __future__ import annotations

import numpy as np

from navsim_lite.metrics import comfort, dac, ddc, ep, nc, ttc

METRICS = (nc, dac, ddc, ttc, ep, comfort)
MULTIPLIERS = (nc.NAME, dac.NAME)
# In NAVSIM's order of summation (EP, TTC, C, DDC), so the last bits agree; DDC is computed but weighs
# nothing in v1.1.
WEIGHTS = {ep.NAME: 5.0, ttc.NAME: 5.0, comfort.NAME: 2.0, ddc.NAME: 0.0}


def pdm_score(columns: dict[str, np.ndarray]) -> np.ndarray:
    """``(P,)`` PDMS from the metric columns ``(P,)`` named as in `MULTIPLIERS` and `WEIGHTS`."""
    names = iter(MULTIPLIERS)
    product = columns[next(names)]
    for name in names:
        product = product * columns[name]
    weighted = np.zeros_like(product)
    for name, weight in WEIGHTS.items():
        weighted = weighted + weight * columns[name]
    return product * (weighted / sum(WEIGHTS.values()))


def aggregate(columns: dict[str, np.ndarray], human: dict[str, float] | None = None):
    """The columns as scored (v1 has no human filter) and the PDMS ``(P,)``."""
    return columns, pdm_score(columns)
