"""Leaderboard figures as PNG bytes (matplotlib, Agg backend: no display needed)."""

from __future__ import annotations

import io
from collections.abc import Mapping, Sequence

import numpy as np

from navsim_lite.evaluation.results import SHORT_NAMES, SUB_SCORES


def _png(figure) -> bytes:
    import matplotlib.pyplot as plt

    buffer = io.BytesIO()
    figure.savefig(buffer, format="png", dpi=110, bbox_inches="tight")
    plt.close(figure)
    return buffer.getvalue()


def _pyplot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def metrics_bars(labels: Sequence[str], metrics: Sequence[Mapping[str, float | None]]) -> bytes:
    """Grouped bars: one group per metric (PDMS first), one bar per run."""
    plt = _pyplot()
    names = ["pdms", *SUB_SCORES]
    x = np.arange(len(names))
    width = 0.8 / max(len(labels), 1)
    figure, axes = plt.subplots(figsize=(max(6.0, 1.2 * len(names) + 0.3 * len(labels)), 3.6))
    for i, (label, values) in enumerate(zip(labels, metrics, strict=True)):
        heights = [100.0 * (values.get(n) or 0.0) for n in names]
        axes.bar(x + (i - (len(labels) - 1) / 2) * width, heights, width, label=label)
    axes.set_xticks(x, [SHORT_NAMES[n] for n in names])
    axes.set_ylabel("score x 100")
    axes.set_ylim(0, 105)
    axes.legend(fontsize=8, ncols=min(len(labels), 4), loc="upper center", bbox_to_anchor=(0.5, -0.1))
    axes.grid(axis="y", alpha=0.3)
    return _png(figure)


def score_distributions(labels: Sequence[str], scores: Sequence[Sequence[float]]) -> bytes:
    """Cumulative distribution of per-token scores of each run (higher curve = worse agent)."""
    plt = _pyplot()
    figure, axes = plt.subplots(figsize=(6.0, 3.4))
    for label, values in zip(labels, scores, strict=True):
        values = np.sort(np.asarray(values, dtype=float))
        if len(values):
            axes.step(values, np.arange(1, len(values) + 1) / len(values), where="post", label=label)
    axes.set_xlabel("per-token score")
    axes.set_ylabel("fraction of tokens <= score")
    axes.set_xlim(0, 1)
    axes.legend(fontsize=8)
    axes.grid(alpha=0.3)
    return _png(figure)


def plans_figure(token: str, plans: Mapping[str, np.ndarray]) -> bytes:
    """Each run's driven plan of one token in the ego frame (x forward, drawn upwards)."""
    plt = _pyplot()
    figure, axes = plt.subplots(figsize=(3.2, 3.6))
    for label, poses in plans.items():
        axes.plot(-poses[:, 1], poses[:, 0], marker="o", markersize=3, label=label)
    axes.plot([0], [0], marker="s", color="black")
    axes.set_aspect("equal", adjustable="datalim")
    axes.set_xlabel("lateral (m): left < 0 < right")
    axes.set_ylabel("x forward (m)")
    axes.set_title(token, fontsize=8)
    axes.legend(fontsize=6)
    axes.grid(alpha=0.3)
    return _png(figure)
