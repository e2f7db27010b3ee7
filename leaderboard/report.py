"""The HTML leaderboard: a table of runs with PDMS and sub-scores, figures, and a per-token drill-down
with the scorer's explanations. Every user-provided string (agent names, tokens, explanations, error
messages, paths) goes through `html.escape`; figures are embedded as base64 PNGs, so the report is one
self-contained file."""

from __future__ import annotations

import base64
import html
from collections.abc import Sequence
from pathlib import Path

from navsim_lite.evaluation.results import SHORT_NAMES, SUB_SCORES, atomic_write_text
from navsim_lite.leaderboard import plots
from navsim_lite.leaderboard.store import RunResult

MAX_PLAN_FIGURES = 8  # tokens (where the runs disagree most) drawn with every run's plan
# summary.json's "modes" entries shown for multi-modal agents
MODE_METRICS = ("oracle_pdms", "mean_pdms", "driven_is_best_rate", "diversity_m")
MODE_HEADERS = {
    "oracle_pdms": "oracle PDMS",
    "mean_pdms": "mode-mean PDMS",
    "driven_is_best_rate": "driven = best %",
    "diversity_m": "diversity (m)",
}

STYLE = """
body { font-family: system-ui, sans-serif; margin: 2em; color: #222; }
table { border-collapse: collapse; margin: 1em 0; font-size: 0.9em; }
th, td { border: 1px solid #ccc; padding: 0.25em 0.6em; text-align: right; }
th:first-child, td:first-child { text-align: left; }
td.bad { background: #fde2e2; } td.invalid { color: #999; }
details { margin: 0.2em 0; } summary { cursor: pointer; font-family: monospace; }
.explain { font-size: 0.85em; color: #444; text-align: left; }
.figures img { margin: 0.5em; vertical-align: top; }
.warning { background: #fff3cd; padding: 0.5em; }
"""


def escape(value) -> str:
    return html.escape(str(value), quote=True)


def _pct(value) -> str:
    return "–" if value is None else f"{100.0 * float(value):.1f}"


def _img(png: bytes, alt: str) -> str:
    return f'<img alt="{escape(alt)}" src="data:image/png;base64,{base64.b64encode(png).decode("ascii")}">'


def run_labels(runs: Sequence[RunResult]) -> list[str]:
    """Agent names, with the run folder added where several runs share an agent."""
    counts: dict[str, int] = {}
    for run in runs:
        counts[run.agent] = counts.get(run.agent, 0) + 1
    return [run.agent if counts[run.agent] == 1 else f"{run.agent} ({run.path.name})" for run in runs]


def _mode_cell(name: str, modes: dict | None) -> str:
    """One mode column of a run (empty for single-mode runs): scores x 100, diversity in metres."""
    if modes is None:
        return ""
    value = modes.get(name)
    if name != "diversity_m":
        return _pct(value)
    return "–" if value is None else f"{value:.2f}"


def _summary_table(runs: Sequence[RunResult], labels: Sequence[str]) -> str:
    head = "".join(f"<th>{escape(SHORT_NAMES[n])}</th>" for n in SUB_SCORES)
    with_modes = any(run.summary.get("modes") for run in runs)
    head += "".join(f"<th>{escape(MODE_HEADERS[n])}</th>" for n in MODE_METRICS) if with_modes else ""
    lines = [
        "<table><tr><th>#</th><th>agent</th><th>split</th><th>tokens</th><th>failed</th>"
        f"<th>PDMS</th>{head}<th>scorer</th><th>run folder</th></tr>"
    ]
    for rank, (run, label) in enumerate(zip(runs, labels, strict=True), start=1):
        s, m = run.summary, run.summary.get("metrics", {})
        scorer = s.get("scorer", {})
        cells = "".join(f"<td>{_pct(m.get(n))}</td>" for n in SUB_SCORES)
        cells += (
            "".join(f"<td>{_mode_cell(n, s.get('modes'))}</td>" for n in MODE_METRICS) if with_modes else ""
        )
        lines.append(
            f"<tr><td>{rank}</td><td>{escape(label)}</td><td>{escape(s.get('split'))}</td><td>{escape(s.get('num_scenes'))}</td>"
            f"<td>{escape(s.get('num_failed'))}</td><td><b>{_pct(m.get('pdms'))}</b></td>{cells}"
            f"<td>{escape(scorer.get('profile', ''))} {escape(scorer.get('version', ''))}</td><td>{escape(run.path)}</td></tr>"
        )
    lines.append("</table>")
    return "\n".join(lines)


def _version_warning(runs: Sequence[RunResult]) -> str:
    """Runs scored by different scorer code or profiles are not comparable: say so above the table."""
    scorers = {
        (str(r.summary.get("scorer", {}).get("profile")), str(r.summary.get("scorer", {}).get("version")))
        for r in runs
    }
    if len(scorers) <= 1:
        return ""
    listed = ", ".join(f"{p} {v}" for p, v in sorted(scorers))
    return f'<p class="warning"><b>Warning:</b> these runs were scored by different scorers ({escape(listed)}).</p>'


def _token_details(token: str, runs: Sequence[RunResult], labels: Sequence[str]) -> str:
    head = "".join(f"<th>{escape(SHORT_NAMES[n])}</th>" for n in SUB_SCORES)
    rows = []
    scores = []
    for run, label in zip(runs, labels, strict=True):
        row = run.row(token)
        if row is None:
            continue
        if not row.get("valid"):
            rows.append(
                f'<tr><td>{escape(label)}</td><td class="invalid" colspan="{len(SUB_SCORES) + 2}">invalid: '
                f"{escape(row.get('error', ''))}</td></tr>"
            )
            continue
        scores.append(row.get("score"))
        cells = "".join(
            f'<td class="{"bad" if (row.get(n) is not None and row.get(n) < 1) else ""}">{_pct(row.get(n))}</td>'
            for n in SUB_SCORES
        )
        explanations = "; ".join(
            f"{escape(c)}: {escape(readable(row[c]))}"
            for c in run.explanation_columns
            if row.get(c) not in (None, "")
        )
        rows.append(
            f"<tr><td>{escape(label)}</td><td><b>{_pct(row.get('score'))}</b></td>{cells}"
            f'<td class="explain">{explanations}</td></tr>'
        )
    valid = [s for s in scores if s is not None]
    spread = f" (scores {_pct(min(valid))}–{_pct(max(valid))})" if valid else ""
    return (
        f"<details><summary>{escape(token)}{escape(spread)}</summary><table><tr><th>agent</th><th>score</th>{head}"
        f"<th>explanation</th></tr>{''.join(rows)}</table></details>"
    )


def disagreement(token: str, runs: Sequence[RunResult]) -> float:
    scores = [
        r.row(token).get("score") for r in runs if r.row(token) is not None and r.row(token).get("valid")
    ]
    scores = [s for s in scores if s is not None]
    return max(scores) - min(scores) if len(scores) > 1 else 0.0


def readable(value):
    """Numbers as a reader wants them in the drill-down: 16.93, not 16.928844861982974."""
    return f"{value:.2f}" if isinstance(value, float) else value


def most_contested_token(runs: Sequence[RunResult]) -> str:
    tokens = sorted({r["token"] for run in runs for r in run.rows})
    return min(tokens, key=lambda t: (-disagreement(t, runs), t))


def render_report(runs: Sequence[RunResult], title: str = "navsim-lite leaderboard", scene_of=None) -> str:
    """The HTML page. ``scene_of(token)`` gives a token's `Scene` (None where it is not available): the
    plan pictures then show the map and the objects under the plans."""
    labels = run_labels(runs)
    tokens = sorted({r["token"] for run in runs for r in run.rows})
    figures = [
        _img(
            plots.metrics_bars(labels, [run.summary.get("metrics", {}) for run in runs]), "metrics per agent"
        ),
        _img(
            plots.score_distributions(
                labels,
                [
                    [r["score"] for r in run.rows if r.get("valid") and r.get("score") is not None]
                    for run in runs
                ],
            ),
            "per-token score distribution",
        ),
    ]
    contested = sorted(tokens, key=lambda t: (-disagreement(t, runs), t))[:MAX_PLAN_FIGURES]
    plan_figures = []
    for token in contested:
        plans = {
            label: run.plans[token] for run, label in zip(runs, labels, strict=True) if token in run.plans
        }
        if plans:
            scene = scene_of(token) if scene_of is not None else None
            plan_figures.append(_img(plots.plans_figure(token, plans, scene), f"plans of {token}"))
    parts = [
        "<!DOCTYPE html><html><head><meta charset='utf-8'>",
        f"<title>{escape(title)}</title><style>{STYLE}</style></head><body>",
        f"<h1>{escape(title)}</h1>",
        "<p>PDMS is the mean per-token score over valid tokens (NAVSIM v1.1); sub-scores are means over the same "
        "tokens, x 100.</p>",
        _version_warning(runs),
        _summary_table(runs, labels),
        f'<div class="figures">{"".join(figures)}</div>',
    ]
    if plan_figures:
        parts += [
            "<h2>Where the agents disagree most</h2>",
            f'<div class="figures">{"".join(plan_figures)}</div>',
        ]
    parts += [f"<h2>Per-token results ({len(tokens)} tokens)</h2>"]
    parts += [_token_details(t, runs, labels) for t in tokens]
    parts.append("</body></html>")
    return "\n".join(parts)


def write_report(
    runs: Sequence[RunResult], out: Path, title: str = "navsim-lite leaderboard", scene_of=None
) -> Path:
    out = Path(out)
    atomic_write_text(out, render_report(runs, title, scene_of))
    return out
