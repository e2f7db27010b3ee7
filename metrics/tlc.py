"""TLC: traffic light compliance (v2 multiplier, {0, 1}; pdm-score.md §3.4). The ego box touches (shapely
``intersects``) an on-route red lane connector: a corner inside it, crossing edges, or the connector inside
the box. Shapes: red-light contact ``(R, T)``."""

from __future__ import annotations

from collections.abc import Mapping
from typing import TYPE_CHECKING

import numpy as np

from navsim_lite.geometry.boxes import boxes_touch_polygon
from navsim_lite.metrics.base import Explanation, MetricOutput, explained_rows, seconds

if TYPE_CHECKING:
    from navsim_lite.scoring.rows import ProposalRows

NAME = "traffic_light_compliance"


def traffic_light_compliance(red_light_contact: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """TLC ``(P,)`` and the first contact step ``(P,)`` (inf if none) from ``red_light_contact (P, T)``:
    whether the ego box touches an on-route red lane connector at each step."""
    touched = red_light_contact.any(axis=-1)
    first = np.where(touched, np.argmax(red_light_contact, axis=-1).astype(np.float64), np.inf)
    return np.where(touched, 0.0, 1.0), first


def red_light_contact(rows: ProposalRows) -> np.ndarray:
    """``(R, T)`` whether the ego box touches a lane of its scene that is red at that step."""
    red = np.zeros((rows.num_rows, rows.num_steps), dtype=bool)
    for s, scene in enumerate(rows.pack.scenes):
        if scene.red_light_lane_ids is None:
            continue
        in_scene = np.flatnonzero(rows.row_scene == s)
        for step in range(min(rows.num_steps, len(scene.red_light_lane_ids))):
            lanes = (
                np.isin(scene.map.ids, list(scene.red_light_lane_ids[step]))
                & rows.pack.is_lane[s, : len(scene.map)]
            )
            for k in np.flatnonzero(lanes):
                corner_inside = rows.in_polygons[in_scene, step, :4, k].any(axis=-1)
                red[in_scene, step] |= boxes_touch_polygon(
                    rows.ego_boxes[in_scene, step], scene.map.index.edges[k], corner_inside
                )
    return red


def evaluate(rows: ProposalRows, terms: Mapping[str, MetricOutput]) -> MetricOutput:
    tlc, tlc_step = traffic_light_compliance(red_light_contact(rows))
    explanations = []
    for p in explained_rows(tlc < 1.0, rows.explain):
        step = int(tlc_step[p])
        at = seconds(step, rows.interval_s)
        explanations.append((p, Explanation(NAME, step, at, f"entered a red light at {at} s")))
    return MetricOutput(tlc, explanations)
