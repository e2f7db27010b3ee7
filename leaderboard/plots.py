"""Leaderboard figures as PNG bytes (matplotlib, Agg backend: no display needed)."""

from __future__ import annotations

import io
from collections.abc import Mapping, Sequence

import numpy as np

from navsim_lite.evaluation.results import SHORT_NAMES, SUB_SCORES
from navsim_lite.scenes.plot import draw_scene, literal_text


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


@literal_text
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


@literal_text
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


def ego_frame_view(origin: np.ndarray):
    """Global points ``(..., 2)`` -> the plan pictures' axes: (y, x) in the ego frame at the global pose
    ``origin``; the horizontal axis is then drawn with left (+y) on the left."""
    from navsim_lite.geometry.se2 import absolute_to_relative

    def view(points: np.ndarray) -> np.ndarray:
        points = np.asarray(points, dtype=np.float64)
        poses = np.concatenate([points, np.zeros((*points.shape[:-1], 1))], axis=-1)
        return absolute_to_relative(origin, poses)[..., [1, 0]]

    return view


@literal_text
def plans_figure(
    token: str, plans: Mapping[str, np.ndarray], scene=None, human: np.ndarray | None = None
) -> bytes:
    """Each run's driven plan of one token in the ego frame: x forward drawn upwards, y (left +) drawn
    leftwards, as seen from above; over the token's map and objects where its ``scene`` is given, and the
    ``human`` log's future (black, dashed) where given. The legend sits below the axes, so it never covers
    a plan."""
    plt = _pyplot()
    figure, axes = plt.subplots(figsize=(3.6, 4.4))
    drawn = [*plans.values(), *([] if human is None else [human])]
    reach = max([float(np.abs(poses[:, :2]).max()) for poses in drawn if len(poses)] + [10.0])
    if scene is not None:
        axes.set_facecolor("#f7f7f2")
        draw_scene(axes, scene, ego_frame_view(scene.current_pose), radius_m=1.5 * reach + 10.0)
    if human is not None:
        axes.plot(
            human[:, 1], human[:, 0], "k--", marker="x", markersize=4, lw=1.2, label="human (log)", zorder=11
        )
    for label, poses in plans.items():
        axes.plot(poses[:, 1], poses[:, 0], marker="o", markersize=3, lw=1.5, label=label, zorder=12)
    axes.plot([0], [0], marker="s", color="black", zorder=13)
    half_width = max(0.5 * reach, 8.0)
    axes.set_xlim(half_width, -half_width)  # y is left-positive: left on the left, as seen from above
    axes.set_ylim(-0.2 * reach - 5.0, 1.1 * reach + 5.0)
    axes.set_aspect("equal", adjustable="box")
    axes.set_xlabel("y (m), left +")
    axes.set_ylabel("x forward (m)")
    axes.set_title(token, fontsize=8)
    axes.legend(fontsize=6, loc="upper center", bbox_to_anchor=(0.5, -0.16), ncols=2, frameon=False)
    axes.grid(alpha=0.3)
    return _png(figure)
