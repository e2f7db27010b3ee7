"""DAC: drivable area compliance (multiplier, {0, 1}; pdm-score.md §3.2).

Shapes: ego-area flags ``(R, T, 3)``; the explanation names the corners of the first step off the
drivable area that lie in no drivable polygon (`ProposalRows.corners_off_drivable`)."""

from __future__ import annotations

from collections.abc import Mapping
from typing import TYPE_CHECKING

import numpy as np

from navsim_lite.geometry.boxes import CORNER_NAMES
from navsim_lite.metrics.base import Explanation, MetricOutput, explained_rows, seconds
from navsim_lite.metrics.ego_area import NON_DRIVABLE_AREA

if TYPE_CHECKING:
    from navsim_lite.scoring.rows import ProposalRows

NAME = "drivable_area_compliance"


def drivable_area_compliance(ego_areas: np.ndarray) -> np.ndarray:
    """``(P,)``: 0 if any corner leaves the drivable area at any step of ``ego_areas (P, T, 3)``, else 1."""
    return np.where(ego_areas[..., NON_DRIVABLE_AREA].any(axis=-1), 0.0, 1.0)


def evaluate(rows: ProposalRows, terms: Mapping[str, MetricOutput]) -> MetricOutput:
    """DAC ``(R,)``; explained by the first step off the drivable area and the corners outside it."""
    areas = rows.ego_areas
    dac = drivable_area_compliance(areas)
    explanations = []
    for p in explained_rows(dac < 1.0, rows.explain):
        step = int(np.argmax(areas[p, :, NON_DRIVABLE_AREA]))
        names = tuple(CORNER_NAMES[c] for c in np.flatnonzero(rows.corners_off_drivable(p, step)))
        at = seconds(step, rows.interval_s)
        explanations.append((p, Explanation(
            NAME, step, at, f"{', '.join(names)} corner(s) left the drivable area at {at} s", corners=names,
        )))  # fmt: skip
    return MetricOutput(dac, explanations)
