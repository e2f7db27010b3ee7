"""The results store: run folders written by `navsim_lite.evaluation` (summary.json, scores.csv,
plans.npz), read back and checked."""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from navsim_lite.errors import InputError
from navsim_lite.evaluation import results


@dataclass(frozen=True, eq=False)
class RunResult:
    path: Path
    summary: dict[str, Any]
    rows: list[dict[str, Any]]
    plans: dict[str, np.ndarray]

    @property
    def agent(self) -> str:
        return str(self.summary.get("agent", self.path.name))

    @property
    def pdms(self) -> float | None:
        return self.summary.get("metrics", {}).get("pdms")

    def row(self, token: str) -> dict[str, Any] | None:
        return self._by_token.get(token)

    @property
    def _by_token(self) -> dict[str, dict[str, Any]]:
        cache = self.__dict__.get("_rows_by_token")
        if cache is None:
            cache = {r["token"]: r for r in self.rows}
            object.__setattr__(self, "_rows_by_token", cache)
        return cache

    @property
    def explanation_columns(self) -> list[str]:
        columns = results.column_order(self.rows)
        return [c for c in columns if c not in results.SCORE_COLUMNS and c != results.ERROR_COLUMN]


def load_run(path: Path) -> RunResult:
    path = Path(path)
    if not path.is_dir():
        raise InputError(f"{path}: not a run folder")
    summary_path = path / results.SUMMARY_FILE
    if not summary_path.is_file():
        raise InputError(f"{path}: no {results.SUMMARY_FILE} (unfinished run? continue it with --resume)")
    summary = results.read_json(summary_path)
    if not isinstance(summary, dict) or "metrics" not in summary:
        raise InputError(f"{summary_path}: no 'metrics' entry (not a navsim-lite summary)")
    rows = results.read_scores_csv(path / results.SCORES_FILE)
    if results.is_v2(rows):  # its score column is EPDMS: a PDMS table would mislabel it
        raise InputError(
            f"{path}: scored with --profile navsim-v2 (EPDMS); leaderboards and tables compare PDMS runs only"
        )
    _check_every_token_scored(path, summary, rows)
    return RunResult(path, summary, rows, results.read_plans(path / results.PLANS_FILE))


def _check_every_token_scored(path: Path, summary: dict[str, Any], rows: list[dict[str, Any]]) -> None:
    """A token missing from scores.csv (a run cut short, an edited file) is an error, never a smaller
    average: every scored token has a row, a failed one too (score 0 and its error)."""
    tokens = [row["token"] for row in rows]
    if len(set(tokens)) != len(tokens):
        repeated = next(t for t in tokens if tokens.count(t) > 1)
        raise InputError(f"{path / results.SCORES_FILE}: token {repeated!r} has more than one row")
    expected = summary.get("num_scenes")
    if expected is not None and expected != len(tokens):
        raise InputError(
            f"{path / results.SCORES_FILE}: {len(tokens)} token rows, but {results.SUMMARY_FILE} says "
            f"num_scenes {expected}: the run is incomplete (continue it with eval --resume)"
        )


def load_runs(paths: Iterable[Path]) -> list[RunResult]:
    """Runs sorted by PDMS (best first; runs without a PDMS last)."""
    runs = [load_run(p) for p in paths]
    if not runs:
        raise InputError("no run folders given")
    return sorted(runs, key=lambda r: (r.pdms is None, -(r.pdms or 0.0), r.agent))
