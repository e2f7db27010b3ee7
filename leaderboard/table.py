"""The headline table of run folders, with confidence intervals: what the README's tables are pasted from.

Each row is one agent (one run, or with ``seeds_group_by="agent"`` all runs of an agent that differ only in
their training seed). A cell is the mean over valid tokens ×100 with its percentile-bootstrap interval over
tokens (`navsim_lite.evaluation.statistics`); for several seeds, the mean ± standard deviation of the runs'
means, and the interval of the per-token scores averaged over the seeds. `paired_comparison` compares two
rows token by token.
"""

from __future__ import annotations

import json
import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

from navsim_lite.errors import InputError
from navsim_lite.evaluation import results, statistics
from navsim_lite.leaderboard.report import MODE_HEADERS, MODE_METRICS, run_labels
from navsim_lite.leaderboard.store import RunResult

SEED_GROUPINGS = ("agent",)
TABLE_METRICS = (*results.SUB_SCORES, "pdms")  # README order: sub-scores, then PDMS


@dataclass(frozen=True)
class AgentRow:
    """One row of the table: a label and the runs whose per-token scores it pools."""

    label: str
    runs: tuple[RunResult, ...]

    @property
    def tokens(self) -> frozenset[str]:
        return frozenset(r["token"] for run in self.runs for r in run.rows)

    def token_values(self, column: str) -> dict[str, float]:
        """``column`` per token, averaged over the runs where that token is valid (sorted by token)."""
        pooled: dict[str, list[float]] = {}
        for run in self.runs:
            for row in run.rows:
                value = row.get(column)
                if row.get("valid") and value is not None and not math.isnan(float(value)):
                    pooled.setdefault(row["token"], []).append(float(value))
        return {token: math.fsum(v) / len(v) for token, v in sorted(pooled.items())}


def agent_rows(runs: Sequence[RunResult], seeds_group_by: str | None = None) -> list[AgentRow]:
    """One row per run, or with ``seeds_group_by="agent"`` one per agent (its runs must be seed replicas:
    same agent config, scorer and tokens, and not the same checkpoint and run seed twice)."""
    if seeds_group_by is None:
        return [AgentRow(label, (run,)) for run, label in zip(runs, run_labels(runs), strict=True)]
    if seeds_group_by not in SEED_GROUPINGS:
        raise InputError(f"--seeds-group-by {seeds_group_by!r}: expected one of {', '.join(SEED_GROUPINGS)}")
    groups: dict[str, list[RunResult]] = {}
    for run in runs:
        groups.setdefault(run.agent, []).append(run)
    for agent, members in groups.items():
        _check_seed_replicas(agent, members)
    return [AgentRow(agent, tuple(members)) for agent, members in groups.items()]


def _replica_fields(run: RunResult) -> dict[str, Any]:
    """What seed replicas of one agent share."""
    return {
        "agent config": run.summary.get("agent_config"),
        "scorer": run.summary.get("scorer"),
        "tokens": sorted(row["token"] for row in run.rows),
    }


def _same_settings(a: Any, b: Any) -> bool:
    """Configurations agree on every field both have: a field that one run's code did not know yet (or no
    longer knew) cannot have made its runs differ."""
    if isinstance(a, dict) and isinstance(b, dict):
        return all(_same_settings(a[key], b[key]) for key in a.keys() & b.keys())
    return a == b


def _check_seed_replicas(agent: str, runs: Sequence[RunResult]) -> None:
    shared = _replica_fields(runs[0])
    identities: dict[tuple, RunResult] = {}
    for run in runs:
        for what, value in _replica_fields(run).items():
            same = _same_settings(value, shared[what]) if what == "agent config" else value == shared[what]
            if not same:
                raise InputError(
                    f"--seeds-group-by agent: runs {runs[0].path} and {run.path} of {agent!r} differ in their "
                    f"{what}, so they are not seed replicas"
                )
        identity = (run.summary.get("checkpoint_sha256"), run.summary.get("seed"))
        if identity in identities:
            raise InputError(
                f"--seeds-group-by agent: runs {identities[identity].path} and {run.path} of {agent!r} have the "
                "same checkpoint and seed (the same run twice?)"
            )
        identities[identity] = run


def _metric_cell(row: AgentRow, name: str) -> dict[str, Any]:
    column = results.METRIC_COLUMNS[name]
    values = list(row.token_values(column).values())
    interval = statistics.bootstrap_interval(values)
    run_means = [results.mean_of_valid(run.rows, column) for run in row.runs]
    run_means = [m for m in run_means if m is not None]
    mean, std = statistics.seed_spread(run_means) if run_means else (None, None)
    return {"mean": mean, "std": std, "ci": None if interval is None else list(interval)}


def _mode_cells(row: AgentRow) -> dict[str, Any] | None:
    summaries = [results.mode_summary(run.rows) for run in row.runs]
    if any(s is None for s in summaries):
        return None
    cells = {}
    for name in MODE_METRICS:
        mean, std = statistics.seed_spread([s[name] for s in summaries])
        cells[name] = {"mean": mean, "std": std}
    return {"k": summaries[0]["k"], **cells}


def headline_table(runs: Sequence[RunResult], seeds_group_by: str | None = None) -> dict[str, Any]:
    """The table as plain data (scores as fractions, not ×100), best PDMS first."""
    rows = []
    for row in agent_rows(runs, seeds_group_by):
        rows.append(
            {
                "agent": row.label,
                "runs": [str(run.path) for run in row.runs],
                "checkpoints_sha256": [run.summary.get("checkpoint_sha256") for run in row.runs],
                "num_tokens": len(row.tokens),
                "num_valid": len(row.token_values("score")),
                "metrics": {name: _metric_cell(row, name) for name in TABLE_METRICS},
                "modes": _mode_cells(row),
            }
        )
    rows.sort(key=lambda r: (r["metrics"]["pdms"]["mean"] is None, -(r["metrics"]["pdms"]["mean"] or 0.0)))
    return {
        "bootstrap": statistics.bootstrap_settings(),
        "seeds_group_by": seeds_group_by,
        "rows": rows,
        "notes": _comparability_notes(runs),
    }


def _comparability_notes(runs: Sequence[RunResult]) -> list[str]:
    """What makes the rows not directly comparable: different scorers or token sets."""
    notes = []
    scorers = {json.dumps(run.summary.get("scorer", {}), sort_keys=True) for run in runs}
    if len(scorers) > 1:
        notes.append("the runs were scored by different scorers (profile or code version)")
    if len({frozenset(r["token"] for r in run.rows) for run in runs}) > 1:
        notes.append("the runs were scored on different tokens")
    return notes


def paired_comparison(
    runs: Sequence[RunResult], first: str, second: str, seeds_group_by: str | None = None
) -> dict[str, Any]:
    """Per-token PDMS differences ``first - second`` (rows named by their table label) over the tokens
    valid in both, with the bootstrap interval of the mean difference and its sign-flip p-value. Refuses
    rows scored on different tokens."""
    rows = {row.label: row for row in agent_rows(runs, seeds_group_by)}
    for label in (first, second):
        if label not in rows:
            raise InputError(f"--paired: no row {label!r} in the table (rows: {', '.join(sorted(rows))})")
    a, b = rows[first], rows[second]
    if a.tokens != b.tokens:
        only_a, only_b = sorted(a.tokens - b.tokens), sorted(b.tokens - a.tokens)
        example = (only_a or only_b)[0]
        raise InputError(
            f"--paired {first} {second}: scored on different tokens ({len(only_a)} only in {first}, "
            f"{len(only_b)} only in {second}, e.g. {example}); pair runs of the same tokens"
        )
    return paired_metric(a, b, "pdms", context=f"--paired {first} {second}")


def paired_metric(a: AgentRow, b: AgentRow, metric: str, context: str) -> dict[str, Any]:
    """``metric`` (``pdms`` or a sub-score) of rows ``a - b`` token by token over the tokens valid in
    both (the caller has checked that they have the same tokens); ``context`` starts the error that no
    token is valid in both."""
    column = results.METRIC_COLUMNS[metric]
    values_a, values_b = a.token_values(column), b.token_values(column)
    common = sorted(values_a.keys() & values_b.keys())
    if not common:
        raise InputError(f"{context}: no token is valid in both")
    difference = statistics.paired_difference([values_a[t] for t in common], [values_b[t] for t in common])
    return {
        "first": a.label,
        "second": b.label,
        "metric": metric,
        "num_tokens": difference.num_tokens,
        "num_excluded": len(a.tokens) - len(common),
        "first_mean": math.fsum(values_a[t] for t in common) / len(common),
        "second_mean": math.fsum(values_b[t] for t in common) / len(common),
        "mean_difference": difference.mean,
        "ci": [difference.low, difference.high],
        "p_value": difference.p_value,
        "significant": difference.significant,
    }


# --- markdown ------------------------------------------------------------------------------------------
P_VALUE_METHOD = (
    f"two-sided sign-flip permutation test of a zero mean difference "
    f"({statistics.BOOTSTRAP_RESAMPLES:,} random flips, seed {statistics.BOOTSTRAP_SEED})"
)


def p_value_text(p: float) -> str:
    """A Monte Carlo p-value cannot be below 1 / (resamples + 1): print that bound as such."""
    floor = 1.0 / (statistics.BOOTSTRAP_RESAMPLES + 1)
    return f"< {floor:.4f}" if p <= floor else f"{p:.4f}"


def x100(value: float | None) -> str:
    """A score (a fraction) as the tables print it: x 100 to one decimal, "–" where there is none."""
    return "–" if value is None else f"{100.0 * value:.1f}"


def _score_cell(cell: dict[str, Any], bold: bool = False) -> str:
    if cell["mean"] is None:
        return "–"
    text = f"**{x100(cell['mean'])}**" if bold else x100(cell["mean"])
    if cell["std"] is not None:
        text += f" ± {x100(cell['std'])}"
    if cell["ci"] is not None:
        text += f" [{x100(cell['ci'][0])}, {x100(cell['ci'][1])}]"
    return text


def _mode_cell(name: str, modes: dict[str, Any] | None) -> str:
    if modes is None:
        return "–"
    cell = modes[name]
    scaled = (lambda v: f"{v:.2f}") if name == "diversity_m" else x100
    text = scaled(cell["mean"])
    return text if cell["std"] is None else f"{text} ± {scaled(cell['std'])}"


def _markdown_table(header: Sequence[str], align: Sequence[str], lines: Sequence[Sequence[str]]) -> list[str]:
    return [
        "| " + " | ".join(header) + " |",
        "| " + " | ".join(align) + " |",
        *("| " + " | ".join(cells) + " |" for cells in lines),
    ]


def render_markdown(table: dict[str, Any], paired: dict[str, Any] | None = None) -> str:
    grouped = table["seeds_group_by"] is not None
    with_modes = any(row["modes"] is not None for row in table["rows"])
    header = [
        "agent",
        *(["seeds"] if grouped else []),
        "tokens",
        *(results.SHORT_NAMES[n] for n in TABLE_METRICS),
    ]
    header += [MODE_HEADERS[n] for n in MODE_METRICS] if with_modes else []
    lines = []
    for row in table["rows"]:
        cells = [row["agent"].replace("|", "\\|"), *([str(len(row["runs"]))] if grouped else [])]
        cells.append(str(row["num_valid"]))
        cells += [_score_cell(row["metrics"][n], bold=n == "pdms") for n in TABLE_METRICS]
        cells += [_mode_cell(n, row["modes"]) for n in MODE_METRICS] if with_modes else []
        lines.append(cells)
    out = _markdown_table(header, [":--", *["--:"] * (len(header) - 1)], lines)
    settings = table["bootstrap"]
    out += [
        "",
        f"Scores ×100: mean over valid tokens [{settings['level']:.0%} {settings['method']}, "
        f"{settings['resamples']:,} resamples, seed {settings['seed']}]"
        + ("; ± standard deviation of the mean over training seeds." if grouped else "."),
    ]
    if with_modes:
        out.append(
            "Modes: oracle = best of the K scored modes per token, mode-mean = mean over the K modes, "
            "driven = best: share of tokens where the driven plan scores as high as the best mode, "
            "diversity: mean pairwise distance between mode endpoints."
        )
    out += [f"Note: {note}." for note in table["notes"]]
    if paired is not None:
        out += ["", *render_paired_markdown(paired)]
    return "\n".join(out) + "\n"


def render_paired_markdown(paired: dict[str, Any]) -> list[str]:
    def signed(value: float) -> str:
        return f"{100.0 * value:+.1f}"

    low, high = paired["ci"]
    line = [
        f"{paired['first']} − {paired['second']}".replace("|", "\\|"),
        str(paired["num_tokens"]),
        signed(paired["mean_difference"]),
        f"[{signed(low)}, {signed(high)}]",
        p_value_text(paired["p_value"]),
        "yes" if paired["significant"] else "no",
    ]
    header = [
        "comparison",
        "tokens",
        "Δ PDMS ×100",
        f"{statistics.CONFIDENCE_LEVEL:.0%} interval",
        "p",
        "significant",
    ]
    out = _markdown_table(header, [":--", "--:", "--:", ":--", "--:", ":--"], [line])
    out.append("")
    out.append(
        "Per-token PDMS differences on the tokens both score validly; significant: the bootstrap interval of "
        f"the mean difference excludes 0; p: {P_VALUE_METHOD}."
    )
    if paired["num_excluded"]:
        excluded = paired["num_excluded"]
        out.append(f"{excluded} token{'' if excluded == 1 else 's'} invalid in either row left out.")
    return out


__all__ = [
    "AgentRow",
    "agent_rows",
    "headline_table",
    "p_value_text",
    "paired_comparison",
    "paired_metric",
    "render_markdown",
    "render_paired_markdown",
    "x100",
]
