"""The progress bar of every long command: what is being done, a bar, done / total, the command's own
columns, elapsed and remaining time. rich is imported only when a bar is made (command start-up stays fast)."""

from __future__ import annotations


def counting_progress(*fields: str, description_style: str = "none", remaining: bool = True, **options):
    """A `rich.progress.Progress` with ``fields`` (TextColumn templates such as ``"PDMS {task.fields[pdms]}"``)
    between the counts and the times; ``options`` (``console``, ``transient``...) go to `Progress`. The
    description is never read as markup: it holds file, log and agent names."""
    from rich.progress import (
        BarColumn,
        MofNCompleteColumn,
        Progress,
        TextColumn,
        TimeElapsedColumn,
        TimeRemainingColumn,
    )

    columns = [
        TextColumn("{task.description}", style=description_style, markup=False),
        BarColumn(),
        MofNCompleteColumn(),
        *(TextColumn(field) for field in fields),
        TimeElapsedColumn(),
    ]
    if remaining:
        columns.append(TimeRemainingColumn())
    return Progress(*columns, **options)
