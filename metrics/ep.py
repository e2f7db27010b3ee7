"""EP: ego progress along the route centreline (weighted 5, [0, 1]; pdm-score.md §3.5).

Shapes: ``(R,)`` per proposal. EP runs after the multipliers: v1 masks the progress with their product,
and the normaliser is the largest masked progress the proposal is compared with."""

from __future__ import annotations

from collections.abc import Mapping
from typing import TYPE_CHECKING

import numpy as np

from navsim_lite.metrics.base import Explanation, MetricOutput, explained_rows

if TYPE_CHECKING:
    from navsim_lite.scoring.rows import ProposalRows

NAME = "ego_progress"
PROGRESS_DISTANCE_THRESHOLD_M = 5.0


def raw_progress(start_measure: np.ndarray, end_measure: np.ndarray) -> np.ndarray:
    """``(P,)`` metres: centreline arc length of the last centre minus the first, clipped at 0."""
    return np.maximum(end_measure - start_measure, 0.0)  # what np.clip(x, 0.0, None) calls


def ego_progress_v1(progress: np.ndarray, multiplier: np.ndarray, normaliser: np.ndarray) -> np.ndarray:
    """v1.1 normalisation of ``progress (P,)``: masked by the multiplier product ``(P,)`` and divided by
    ``normaliser (P,)`` (the largest masked progress it is compared with); below 5 m every proposal gets 1,
    except 0 where its multiplier is 0."""
    masked = progress * multiplier
    with np.errstate(divide="ignore", invalid="ignore"):
        normalised = masked / normaliser
    below = np.where(multiplier == 0.0, 0.0, 1.0)
    return np.where(normaliser > PROGRESS_DISTANCE_THRESHOLD_M, normalised, below)


def ego_progress_v2(progress: np.ndarray, normaliser: np.ndarray) -> np.ndarray:
    """v2 normalisation: unmasked numerator, clipped to [0, 1]; 1 when the normaliser is <= 5 m."""
    with np.errstate(divide="ignore", invalid="ignore"):
        normalised = np.clip(progress / normaliser, 0.0, 1.0)
    return np.where(normaliser > PROGRESS_DISTANCE_THRESHOLD_M, normalised, 1.0)


def normalisers(
    masked_progress: np.ndarray,
    semantics: str,
    reference_index=0,
    groups: np.ndarray | None = None,
    valid: np.ndarray | None = None,
) -> np.ndarray:
    """``(P,)`` EP denominators. ``"candidate"``: each proposal against its scene's reference only (how
    NAVSIM scores it as the agent); ``"batch"``: the maximum over the valid proposals of its scene (how
    PDM-Closed uses the scorer). ``groups (P,)``: the scene of each proposal (default: all one scene);
    ``reference_index``: the reference's row, or ``(S,)`` one per scene."""
    groups = np.zeros(len(masked_progress), dtype=np.int64) if groups is None else groups
    if semantics == "batch":
        candidates = masked_progress if valid is None else np.where(valid, masked_progress, -np.inf)
        best = np.full(int(groups.max(initial=0)) + 1, -np.inf)
        np.maximum.at(best, groups, candidates)
        return best[groups]
    references = np.atleast_1d(reference_index)
    return np.maximum(masked_progress, masked_progress[references[groups]])


def evaluate(rows: ProposalRows, terms: Mapping[str, MetricOutput]) -> MetricOutput:
    """EP ``(R,)`` from the centreline progress of the ego centre; details: the raw progress (metres)."""
    first_and_last = rows.centres[:, :: rows.num_steps - 1]  # steps 0 and T - 1 (T >= 2), a view
    measures = rows.pack.centerlines.project(first_and_last, rows.row_scene)
    progress = raw_progress(measures[:, 0], measures[:, 1])
    missing = [name for name in rows.multipliers if name not in terms]
    if missing:
        raise ValueError(f"EP is masked by {missing}: list those metrics before ep in the formula's METRICS")
    first, *others = rows.multipliers
    multiplier = terms[first].values
    for name in others:
        multiplier = multiplier * terms[name].values
    normaliser = normalisers(
        progress * multiplier, rows.semantics, rows.reference_rows, rows.row_scene, rows.valid
    )
    if rows.version == "v1":
        ep = ego_progress_v1(progress, multiplier, normaliser)
    else:
        ep = ego_progress_v2(progress, normaliser)
    explanations = []
    for p in explained_rows(ep < 1.0, rows.explain):
        if multiplier[p] == 0.0 and ep[p] == 0.0:
            message = "ego progress is 0 because a multiplier (NC/DAC) failed"
        else:
            message = f"progress {progress[p]:.2f} m of the best {normaliser[p]:.2f} m"
        explanations.append((p, Explanation(NAME, None, None, message)))
    return MetricOutput(ep, explanations, {"progress_raw_m": progress})
