"""Two runs token by token (``navsim-lite compare``): the paired difference of PDMS and of every sub-score
with its bootstrap interval and sign-flip p-value (`navsim_lite.leaderboard.table.paired_metric`), and the
tokens where the two runs' PDMS differ most. Runs are compared only where a difference can mean something:
the same split (fingerprint), the same tokens, the same scorer profile."""

from __future__ import annotations

import math
from typing import Any

from navsim_lite.errors import InputError
from navsim_lite.evaluation import results, statistics
from navsim_lite.leaderboard.report import run_labels
from navsim_lite.leaderboard.store import RunResult
from navsim_lite.leaderboard.table import (
    P_VALUE_METHOD,
    AgentRow,
    p_value_text,
    paired_metric,
    x100,
)

DEFAULT_TOP = 10
CHANGE_TOLERANCE = 1e-9  # sub-scores that differ by less are the same (float noise)


def _scorer_field(run: RunResult, key: str) -> Any:
    scorer = run.summary.get("scorer")
    return scorer.get(key) if isinstance(scorer, dict) else None


def check_comparable(a: RunResult, b: RunResult) -> None:
    """One line naming both runs and the field where they differ: their split fingerprint, their scorer
    profile or their token sets."""
    fields = {
        "split_fingerprint": (a.summary.get("split_fingerprint"), b.summary.get("split_fingerprint")),
        "scorer.profile": (_scorer_field(a, "profile"), _scorer_field(b, "profile")),
    }
    for field, (first, second) in fields.items():
        if first != second:
            raise InputError(
                f"compare: {a.path} and {b.path} are not comparable: summary.json field {field!r} differs "
                f"({first!r} vs {second!r})"
            )
    tokens_a, tokens_b = {r["token"] for r in a.rows}, {r["token"] for r in b.rows}
    if tokens_a != tokens_b:
        only_a, only_b = sorted(tokens_a - tokens_b), sorted(tokens_b - tokens_a)
        raise InputError(
            f"compare: {a.path} and {b.path} are not comparable: scores.csv field 'token' differs "
            f"({len(only_a)} tokens only in the first, {len(only_b)} only in the second, e.g. "
            f"{(only_a or only_b)[0]!r})"
        )


def _labels(a: RunResult, b: RunResult) -> tuple[str, str]:
    first, second = run_labels([a, b])
    return (first, second) if first != second else (str(a.path), str(b.path))


def compare_runs(a: RunResult, b: RunResult, top: int = DEFAULT_TOP) -> dict[str, Any]:
    """The comparison as plain data (scores as fractions): ``metrics`` (one paired difference per metric,
    PDMS first) and ``tokens`` (the ``top`` tokens valid in both with the largest PDMS difference)."""
    check_comparable(a, b)
    label_a, label_b = _labels(a, b)
    row_a, row_b = AgentRow(label_a, (a,)), AgentRow(label_b, (b,))
    context = f"compare {a.path} {b.path}"
    metrics = [paired_metric(row_a, row_b, name, context) for name in ("pdms", *results.SUB_SCORES)]
    scores_a, scores_b = row_a.token_values("score"), row_b.token_values("score")
    common = scores_a.keys() & scores_b.keys()
    ranked = sorted(common, key=lambda t: (-abs(scores_a[t] - scores_b[t]), t))[:top]
    tokens = [
        {
            "token": token,
            "first": scores_a[token],
            "second": scores_b[token],
            "difference": scores_a[token] - scores_b[token],
            "changed": _changed_sub_scores(a.row(token), b.row(token)),
        }
        for token in ranked
    ]
    return {
        "first": {"label": label_a, "run": str(a.path)},
        "second": {"label": label_b, "run": str(b.path)},
        "split_fingerprint": a.summary.get("split_fingerprint"),
        "scorer": {"first": a.summary.get("scorer"), "second": b.summary.get("scorer")},
        "bootstrap": statistics.bootstrap_settings(),
        "p_value": P_VALUE_METHOD,
        "metrics": metrics,
        "tokens": tokens,
    }


def _changed_sub_scores(row_a: dict[str, Any], row_b: dict[str, Any]) -> dict[str, list[float | None]]:
    changed = {}
    for name in results.SUB_SCORES:
        first, second = row_a.get(name), row_b.get(name)
        same = (
            first is not None and second is not None and math.isclose(first, second, abs_tol=CHANGE_TOLERANCE)
        )
        if not same and not (first is None and second is None):
            changed[name] = [first, second]
    return changed


def _cell(text) -> str:
    return str(text).replace("|", "\\|")  # a pipe in a name would split its markdown cell


def render_comparison(comparison: dict[str, Any]) -> str:
    """Markdown: the paired differences, then the tokens where the runs differ most."""
    first, second = comparison["first"]["label"], comparison["second"]["label"]
    scorers = comparison["scorer"]
    lines = [f"{first} ({comparison['first']['run']}) − {second} ({comparison['second']['run']})", ""]
    if scorers["first"] != scorers["second"]:
        lines += [f"Note: the scorers' versions differ ({scorers['first']} vs {scorers['second']}).", ""]
    lines += [
        f"| metric | tokens | {_cell(first)} | {_cell(second)} | Δ ×100 | "
        f"{statistics.CONFIDENCE_LEVEL:.0%} interval | p | significant |",
        "| :-- | --: | --: | --: | --: | :-- | --: | :-- |",
    ]
    for m in comparison["metrics"]:
        low, high = m["ci"]
        lines.append(
            f"| {results.SHORT_NAMES[m['metric']]} | {m['num_tokens']} | {x100(m['first_mean'])} | "
            f"{x100(m['second_mean'])} | {100 * m['mean_difference']:+.1f} | "
            f"[{100 * low:+.1f}, {100 * high:+.1f}] | {p_value_text(m['p_value'])} | "
            f"{'yes' if m['significant'] else 'no'} |"
        )
    pdms = comparison["metrics"][0]
    settings = comparison["bootstrap"]
    lines += [
        "",
        f"Per-token differences over the tokens valid in both runs ({pdms['num_excluded']} left out); "
        f"interval: {settings['level']:.0%} {settings['method']} of the mean difference "
        f"({settings['resamples']:,} resamples, seed {settings['seed']}); p: {comparison['p_value']}.",
    ]
    if comparison["tokens"]:
        lines += [
            "",
            f"Tokens where the PDMS differs most ({len(comparison['tokens'])}):",
            "",
            f"| token | {_cell(first)} | {_cell(second)} | Δ ×100 | sub-scores changed |",
            "| :-- | --: | --: | --: | :-- |",
        ]
        for t in comparison["tokens"]:
            changed = ", ".join(
                f"{results.SHORT_NAMES[name]} {x100(x)} → {x100(y)}" for name, (x, y) in t["changed"].items()
            )
            lines.append(
                f"| {_cell(t['token'])} | {x100(t['first'])} | {x100(t['second'])} | "
                f"{100 * t['difference']:+.1f} | {changed or 'none'} |"
            )
    return "\n".join(lines) + "\n"


__all__ = ["DEFAULT_TOP", "check_comparable", "compare_runs", "render_comparison"]
