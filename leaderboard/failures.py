"""Why an agent fails: every sub-score below 1 of a run's scores.csv, grouped by the reason its
explanation gives (the scorer's explanations name the term, the kind of failure, the object and the
time), counted per term and per source.

A reason is the explanation with its numbers and object ids taken out ("at-fault ACTIVE_FRONT_COLLISION
with VEHICLE at # s"), so tokens that fail the same way count together whatever the object or step.
"""

from __future__ import annotations

import re
from collections import Counter, defaultdict
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

from navsim_lite.evaluation.results import SHORT_NAMES, SUB_SCORES, V2_SUB_SCORES, is_v2

EXPLANATION_COLUMN = "explanation"  # the real scorer's "term: text | term: text" column
EXPLANATION_SEPARATOR = " | "
# Object kinds as the explanations name them (upper case words): the id that follows one is dropped.
_OBJECT_ID = re.compile(r"\b([A-Z][A-Z_]+) \S+(?= (?:within|at)\b)")
_NUMBER = re.compile(r"-?\d+(?:\.\d+)?")
# The tail of a log name that tells its egos apart (CommonRoad: one log per recorded car as the ego).
_EGO_SUFFIX = re.compile(r"-ego[^-]*$")
NO_EXPLANATION = "(no explanation)"


def reason_of(text: str) -> str:
    """An explanation's text without its numbers and object ids."""
    return _NUMBER.sub("#", _OBJECT_ID.sub(r"\1", text.strip()))


def source_of(token: str) -> str:
    """The source a token comes from: its log name (the token without its ``.tick``), less an
    ``-ego…`` suffix, so the egos of one recording count together."""
    return _EGO_SUFFIX.sub("", token.rsplit(".", 1)[0])


def _explained_terms(explanation: str) -> dict[str, list[str]]:
    """``term -> [reason, ...]`` of an explanation cell ("term: text | term: text")."""
    out: dict[str, list[str]] = defaultdict(list)
    for part in explanation.split(EXPLANATION_SEPARATOR):
        term, sep, text = part.partition(": ")
        if sep:
            out[term.strip()].append(reason_of(text))
    return out


@dataclass
class Breakdown:
    """Counts of tokens whose sub-score is below 1: per (term, reason), per source and term."""

    tokens: int = 0
    terms: tuple[str, ...] = ()
    reasons: Counter = field(default_factory=Counter)  # (term, reason) -> tokens
    reason_score_sums: Counter = field(default_factory=Counter)  # (term, reason) -> sum of the sub-score
    by_source: dict[str, Counter] = field(default_factory=lambda: defaultdict(Counter))  # source -> term
    source_tokens: Counter = field(default_factory=Counter)


def failure_breakdown(rows: Sequence[Mapping[str, Any]]) -> Breakdown:
    """The breakdown of valid rows (a token counts once per term and reason however often its
    explanation repeats it)."""
    terms = tuple(V2_SUB_SCORES if is_v2(rows) else SUB_SCORES)
    result = Breakdown(terms=terms)
    for row in rows:
        if not row.get("valid"):
            continue
        result.tokens += 1
        source = source_of(str(row["token"]))
        result.source_tokens[source] += 1
        explained = _explained_terms(str(row.get(EXPLANATION_COLUMN) or ""))
        for term in terms:
            value = row.get(term)
            if value is None or float(value) >= 1.0:
                continue
            result.by_source[source][term] += 1
            for reason in set(explained.get(term) or [NO_EXPLANATION]):
                result.reasons[(term, reason)] += 1
                result.reason_score_sums[(term, reason)] += float(value)
    return result


def render_breakdown(breakdown: Breakdown, top: int | None = None) -> str:
    """Two markdown tables: reasons by term (tokens, share of all tokens, the mean sub-score of those
    tokens), and tokens below 1 per source and term."""
    n = max(breakdown.tokens, 1)
    lines = [
        f"{breakdown.tokens} tokens; tokens with the sub-score below 1, by the reason the scorer gives",
        "",
        "| term | reason | tokens | % of tokens | mean sub-score |",
        "|---|---|---:|---:|---:|",
    ]
    for term in breakdown.terms:
        ranked = sorted(
            ((count, reason) for (t, reason), count in breakdown.reasons.items() if t == term),
            key=lambda item: (-item[0], item[1]),
        )
        for count, reason in ranked[:top]:
            mean = breakdown.reason_score_sums[(term, reason)] / count
            lines.append(
                f"| {term} | {reason.replace('|', '/')} | {count} | {100 * count / n:.1f} | {mean:.2f} |"
            )
    short = [SHORT_NAMES.get(t, t) for t in breakdown.terms]
    lines += ["", f"| source | tokens | {' | '.join(short)} |", "|---|---:|" + "---:|" * len(short)]
    for source in sorted(breakdown.source_tokens):
        counts = breakdown.by_source.get(source, Counter())
        cells = " | ".join(str(counts[t]) for t in breakdown.terms)
        lines.append(f"| {source} | {breakdown.source_tokens[source]} | {cells} |")
    return "\n".join(lines) + "\n"
