"""The one signature every metric module shares, its output, and the explanations it writes.

A metric is a module with ``NAME`` (its result column, NAVSIM's name) and

    evaluate(rows: ProposalRows, terms: Mapping[str, MetricOutput]) -> MetricOutput

``rows`` (`navsim_lite.scoring.rows.ProposalRows`) holds R simulated proposals, each in its own scene of a
scene pack, with the per-step ego geometry several metrics share (ego boxes, polygon containment, ego-area
flags), each computed once on first use; ``terms`` holds the outputs of the metrics evaluated before it, by
name (EP reads the multipliers from there). A metric computes its masks, its per-step values, its score
``(R,)`` and its explanations; the score formulas (`pdms`, `epdms`) list the metrics in evaluation order.
Metrics are pure functions of their inputs and never import the scoring driver.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from numba import njit


@dataclass(frozen=True)
class Explanation:
    """Why a term is below 1: the metric, when (step and seconds), what (object token and type, collision
    type), or which ego corners left the drivable area, plus a one-line message."""

    metric: str
    step: int | None
    time_s: float | None
    message: str
    token: str | None = None
    object_type: str | None = None
    collision_type: str | None = None
    corners: tuple[str, ...] = ()

    def as_dict(self) -> dict:
        return {
            k: (list(v) if isinstance(v, tuple) else v)
            for k, v in self.__dict__.items()
            if v not in (None, ())
        }


@dataclass(eq=False)
class MetricOutput:
    """What a metric returns: ``values (R,)`` in [0, 1] (NaN where it does not apply, e.g. EC without a
    previous frame), ``explanations`` as (row, explanation) pairs in row order, and ``details``: arrays
    ``(R, ...)`` the result keeps under these names (e.g. ``comfort_checks``)."""

    values: np.ndarray
    explanations: list[tuple[int, Explanation]] = field(default_factory=list)
    details: dict[str, np.ndarray] = field(default_factory=dict)


def seconds(step, interval_s: float) -> float | None:
    """Step ``step`` in seconds from t0 (None where there is no such step)."""
    return None if not math.isfinite(step) else round(float(step) * interval_s, 10)


def explained_rows(mask: np.ndarray, explain: bool):
    """Rows to write explanations for, as Python ints (none when explanations are switched off)."""
    return np.flatnonzero(mask).tolist() if explain else ()


@njit(cache=True)
def minimum_by_row(num_rows: int, rows: np.ndarray, values: np.ndarray, initial: float) -> np.ndarray:
    """``(num_rows,)`` the least of ``values (E,)`` per row ``rows (E,)``, ``initial`` where a row has none
    (a loop: ``np.minimum.at`` costs several microseconds a call on the few events of a scene)."""
    out = np.full(num_rows, initial)
    for e in range(len(rows)):
        out[rows[e]] = min(out[rows[e]], values[e])
    return out
