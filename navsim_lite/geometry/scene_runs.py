"""Rows of a batch grouped by scene, for the structures that are queried scene by scene (each scene's own
polygons and centreline) rather than joined into one padded pack."""

from __future__ import annotations

from collections.abc import Iterator

import numpy as np


def scene_runs(group: np.ndarray) -> Iterator[tuple[int, slice | np.ndarray]]:
    """(scene, its rows) of each scene that ``group (R,)`` names: a slice where each scene's rows are one
    run (as a batch of scenes lays them out), else the index array of its rows."""
    group = np.asarray(group, dtype=np.int64)
    starts = [0, *(np.flatnonzero(group[1:] != group[:-1]) + 1).tolist(), len(group)]
    runs = group[starts[:-1]].tolist() if len(group) else []
    if len(set(runs)) == len(runs):
        for scene, start, end in zip(runs, starts[:-1], starts[1:], strict=True):
            yield scene, slice(start, end)
        return
    for scene in np.unique(group).tolist():
        yield scene, np.flatnonzero(group == scene)
