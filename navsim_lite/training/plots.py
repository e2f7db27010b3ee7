"""``train.png``: the loss terms per epoch (train solid, val dashed) beside the val PDMS."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from navsim_lite.io.atomic import atomic_write
from navsim_lite.scenes.plot import literal_text


@literal_text  # the title is the agent's name and the legend its loss terms: user strings
def write_training_plot(path: Path, epochs: Sequence[Mapping[str, Any]], title: str) -> None:
    """``epochs``: the per-epoch records of train.json (``train_loss`` and, where validated, ``val``)."""
    figure = training_figure(epochs, title)
    with atomic_write(Path(path)) as stream:
        figure.savefig(stream, format="png", dpi=100)


@literal_text
def training_figure(epochs: Sequence[Mapping[str, Any]], title: str):
    """The figure of `write_training_plot`, drawn (so its tick labels are set)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure
    from matplotlib.ticker import FuncFormatter, MaxNLocator, NullFormatter

    figure = Figure(figsize=(13, 4.5), layout="constrained")
    FigureCanvasAgg(figure)
    losses, scores = figure.subplots(1, 2)
    numbers = [record["epoch"] + 1 for record in epochs]
    for index, term in enumerate(epochs[0]["train_loss"]):
        colour = f"C{index % 10}"
        losses.plot(numbers, [r["train_loss"][term] for r in epochs], "o-", color=colour, label=term)
        validated = [
            (n, r["val"]["loss"][term]) for n, r in zip(numbers, epochs, strict=True) if r.get("val")
        ]
        if validated:
            losses.plot(*zip(*validated, strict=True), "s--", color=colour)  # same colour: one legend entry
    losses.set(xlabel="epoch", ylabel="loss", title="loss terms (val dashed)")
    values = [value for r in epochs for value in r["train_loss"].values()]
    if min(values) > 0 and max(values) > 10 * min(values):  # terms of different magnitudes
        losses.set_yscale("log")
        # plain tick labels: the default log labels are mathtext, which `literal_text` switches off
        losses.yaxis.set_major_formatter(FuncFormatter(lambda value, _: f"{value:g}"))
        losses.yaxis.set_minor_formatter(NullFormatter())
    # outside the axes: the terms are many and their curves fill the plot
    losses.legend(fontsize="small", loc="upper left", bbox_to_anchor=(1.01, 1.0), frameon=False)
    validated = [(n, r["val"]["pdms"]) for n, r in zip(numbers, epochs, strict=True) if r.get("val")]
    if validated:
        scores.plot(*zip(*validated, strict=True), "o-", color="C3")
    scores.set(xlabel="epoch", ylabel="PDMS", ylim=(0, 1), title="val PDMS" if validated else "not validated")
    for axes in (losses, scores):
        axes.xaxis.set_major_locator(MaxNLocator(integer=True))
    figure.suptitle(title)
    figure.canvas.draw()
    return figure
