"""The leaderboard site (``navsim-lite leaderboard RUN_DIRS --out DIR``): a folder of static pages that
works from file:// and offline (no CDN, no fetches; pictures are PNG files beside the pages).

- ``index.html``: one table per split fingerprint, labelled canonical, custom or unknown as the runs'
  summary.json ``split_canonical`` says (true, false, absent): agents x sub-scores and PDMS with their
  bootstrap intervals (`navsim_lite.leaderboard.table.headline_table`, seed replicas aggregated as in
  ``report table --seeds-group-by``) and, for agents with modes, the best-of-K (oracle) and mode columns.
  A click on a header sorts the table (a small inline script); without JavaScript it stays in PDMS order.
  ``index.html#sort=KEY`` (``#sort=KEY-asc``) opens it sorted by the column whose ``data-key`` is KEY.
- ``agents/*.html``: a row's sub-score histograms (CSS bars), worst tokens and failure reasons (the error column of
  invalid tokens, and how often each term is below 1 with the scorer's most common explanations).
- ``tokens/*.html`` for a few tokens (the most contested, then the worst, and any asked for): the
  bird's-eye picture with the human's and every run's driven plan, and each run's scores with the
  scorer's explanation of every term below 1.

Every user string (agent names, tokens, paths, explanations, errors) goes through `html.escape`; file
names are slugs of them."""

from __future__ import annotations

import hashlib
import math
import re
from collections import Counter
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from navsim_lite.errors import InputError
from navsim_lite.evaluation import results
from navsim_lite.evaluation.results import SHORT_NAMES, SUB_SCORES, atomic_write_bytes, atomic_write_text
from navsim_lite.leaderboard import plots
from navsim_lite.leaderboard.failures import EXPLANATION_COLUMN, EXPLANATION_SEPARATOR
from navsim_lite.leaderboard.report import (
    MODE_HEADERS,
    MODE_METRICS,
    STYLE,
    disagreement,
    escape,
    readable,
    run_labels,
)
from navsim_lite.leaderboard.store import RunResult
from navsim_lite.leaderboard.table import TABLE_METRICS, AgentRow, agent_rows, headline_table, x100

DEFAULT_TOKEN_PAGES = 20
WORST_TOKENS = 15
HISTOGRAM_BINS = 10
SCENE_LESS_NOTE = "scene not available: the plans are drawn without the map"

SITE_STYLE = """
th[data-key] { cursor: pointer; } th[aria-sort=descending]::after { content: " ▼"; }
th[aria-sort=ascending]::after { content: " ▲"; }
.ci { color: #666; font-size: 0.8em; white-space: nowrap; }
td.text, th.text { text-align: left; } td.nowrap { white-space: nowrap; } div.wide { overflow-x: auto; }
table.sortable th, table.sortable td { padding: 0.2em 0.4em; } img.bev { width: 440px; }
h2.split { margin-top: 2em; font-size: 1.1em; } .custom { color: #a05a00; } .unknown { color: #666; }
ul.explain { margin: 0; padding-left: 1.2em; }
nav a { margin-right: 1em; }
.hists { display: flex; flex-wrap: wrap; gap: 1em; } figure.hist { margin: 0; font-size: 0.8em; }
figure.hist div { display: flex; align-items: flex-end; height: 80px; width: 150px;
  border-bottom: 1px solid #444; gap: 1px; }
figure.hist span { flex: 1; background: #4a7ab5; min-height: 1px; }
"""

SORT_SCRIPT = """
(function () {
  "use strict";
  function key(cell) {
    var value = cell.getAttribute("data-v");
    if (value === null) return cell.textContent.trim().toLowerCase();
    return value === "" ? null : parseFloat(value);
  }
  function order(a, b, ascending) {
    if (a === b) return 0;
    if (a === null) return 1;  /* empty cells last, either way */
    if (b === null) return -1;
    return (a < b ? -1 : 1) * (ascending ? 1 : -1);
  }
  function sortTable(table, column, ascending) {
    var body = table.tBodies[0];
    var rows = Array.prototype.slice.call(body.rows);
    rows.sort(function (r, s) {
      return order(key(r.cells[column]), key(s.cells[column]), ascending) || r.dataset.rank - s.dataset.rank;
    });
    rows.forEach(function (row) { body.appendChild(row); });
    var headers = table.tHead.rows[0].cells;
    for (var i = 0; i < headers.length; i++) headers[i].removeAttribute("aria-sort");
    headers[column].setAttribute("aria-sort", ascending ? "ascending" : "descending");
  }
  function sortBy(name, ascending) {
    document.querySelectorAll("table.sortable").forEach(function (table) {
      var headers = table.tHead.rows[0].cells;
      for (var i = 0; i < headers.length; i++) {
        if (headers[i].getAttribute("data-key") === name) sortTable(table, i, ascending);
      }
    });
  }
  window.navsimSort = sortBy;
  document.querySelectorAll("table.sortable").forEach(function (table) {
    Array.prototype.forEach.call(table.tHead.rows[0].cells, function (header, column) {
      header.addEventListener("click", function () {
        /* first click: numbers best (highest) first, text A to Z; then the other way */
        var current = header.getAttribute("aria-sort");
        var ascending = current ? current === "descending" : header.getAttribute("data-type") === "text";
        sortTable(table, column, ascending);
      });
    });
  });
  var asked = /^#sort=(\\w+?)(-asc)?$/.exec(window.location.hash);
  if (asked) sortBy(asked[1], Boolean(asked[2]));
})();
"""


def slug(text: str) -> str:
    """A file name for any string: its ASCII letters, digits and ``-_.``, and a short hash of the whole
    (so that two strings never share a file)."""
    safe = "".join(c if (c.isascii() and c.isalnum()) or c in "-_." else "_" for c in text)[:60]
    return f"{safe.strip('.') or 'x'}-{hashlib.blake2b(text.encode(), digest_size=4).hexdigest()}"


def split_status(runs: Sequence[RunResult]) -> str:
    """canonical where every run's summary.json says ``split_canonical: true``, custom where one says
    false, unknown otherwise (runs written before the key existed)."""
    values = {run.summary.get("split_canonical") for run in runs}
    if values == {True}:
        return "canonical"
    return "custom" if False in values else "unknown"


@dataclass
class _Group:
    """The runs of one split fingerprint: their table and its rows' agent pages."""

    number: int
    fingerprint: str | None
    runs: list[RunResult]
    status: str
    table: dict[str, Any]
    rows: dict[str, AgentRow]  # by table label

    def agent_page(self, label: str) -> str:
        return f"agents/{self.number}-{slug(label)}.html"


def _groups(runs: Sequence[RunResult], seeds_group_by: str | None) -> list[_Group]:
    by_fingerprint: dict[str | None, list[RunResult]] = {}
    for run in runs:
        by_fingerprint.setdefault(run.summary.get("split_fingerprint"), []).append(run)
    ordered = sorted(
        by_fingerprint.items(), key=lambda item: (split_status(item[1]) != "canonical", str(item[0]))
    )
    return [
        _Group(
            number,
            fingerprint,
            members,
            split_status(members),
            headline_table(members, seeds_group_by),
            {row.label: row for row in agent_rows(members, seeds_group_by)},
        )
        for number, (fingerprint, members) in enumerate(ordered, start=1)
    ]


def split_heading(runs: Sequence[RunResult], fingerprint: str | None, status: str) -> str:
    """Plain text: the split names, the fingerprint and whether the split is the canonical one."""
    splits = ", ".join(sorted({str(run.summary.get("split")) for run in runs}))
    label = {
        "canonical": "canonical split",
        "custom": "custom split (not ranked with canonical results)",
        "unknown": "split not known to be canonical",
    }[status]
    return f"split {splits} · fingerprint {fingerprint or 'none'} · {label}"


def markdown_tables(runs: Sequence[RunResult], seeds_group_by: str | None = None) -> str:
    """The README's table (`render_markdown`) of each split fingerprint, headed by its split where the
    runs have several."""
    from navsim_lite.leaderboard.table import render_markdown

    groups = _groups(runs, seeds_group_by)
    if len(groups) == 1:
        return render_markdown(groups[0].table)
    return "\n".join(
        f"### {split_heading(g.runs, g.fingerprint, g.status)}\n\n{render_markdown(g.table)}" for g in groups
    )


# --- pages ----------------------------------------------------------------------------------------------
def _page(title: str, body: str, depth: int, script: str = "") -> str:
    up = "../" * depth
    return (
        "<!DOCTYPE html>\n<html lang='en'><head><meta charset='utf-8'>"
        f"<meta name='viewport' content='width=device-width'><title>{escape(title)}</title>"
        f"<link rel='stylesheet' href='{up}assets/style.css'></head>\n<body>\n"
        + (f"<nav><a href='{up}index.html'>leaderboard</a></nav>\n" if depth else "")
        + f"{body}\n"
        + (f"<script>{script}</script>\n" if script else "")
        + "</body></html>\n"
    )


def _metric_td(cell: dict[str, Any], bold: bool = False) -> str:
    if cell["mean"] is None:
        return '<td data-v="">–</td>'
    text = x100(cell["mean"])
    text = f"<b>{text}</b>" if bold else text
    if cell["std"] is not None:
        text += f" ± {x100(cell['std'])}"
    if cell["ci"] is not None:
        text += f'<br><span class="ci">[{x100(cell["ci"][0])}, {x100(cell["ci"][1])}]</span>'
    return f'<td data-v="{cell["mean"]!r}">{text}</td>'


def _mode_tds(modes: dict[str, Any] | None) -> str:
    if modes is None:
        return '<td data-v="">–</td>' * (len(MODE_METRICS) + 1)
    k = modes["k"]
    cells = [f'<td data-v="{max(k) if isinstance(k, list) else k}">{escape(k)}</td>']
    for name in MODE_METRICS:
        cell = modes[name]
        text = f"{cell['mean']:.2f}" if name == "diversity_m" else x100(cell["mean"])
        if cell["std"] is not None:
            text += f" ± {cell['std']:.2f}" if name == "diversity_m" else f" ± {x100(cell['std'])}"
        cells.append(f'<td data-v="{cell["mean"]!r}">{text}</td>')
    return "".join(cells)


def _agent_table(group: _Group, link_depth: int | None, only: str | None = None) -> str:
    """The group's table (its row ``only``); agent names link to their pages (``link_depth`` None: no
    links)."""
    table = group.table
    grouped = table["seeds_group_by"] is not None
    with_modes = any(row["modes"] is not None for row in table["rows"])
    headers = [("rank", "#", "number"), ("agent", "agent", "text")]
    headers += [("seeds", "seeds", "number")] if grouped else []
    headers += [("tokens", "tokens", "number"), ("failed", "failed", "number")]
    headers += [(name, SHORT_NAMES[name], "number") for name in TABLE_METRICS]
    if with_modes:
        headers += [("k", "K", "number"), *((n, MODE_HEADERS[n], "number") for n in MODE_METRICS)]
    headers += [("scorer", "scorer", "text")]
    head = "".join(
        f'<th data-key="{key}" data-type="{kind}" title="click to sort"'
        + (' aria-sort="descending"' if key == "pdms" else "")  # the order the page is written in
        + (' class="text"' if kind == "text" else "")
        + f">{escape(text)}</th>"
        for key, text, kind in headers
    )
    body = []
    for rank, row in enumerate(table["rows"], start=1):
        if only is not None and row["agent"] != only:
            continue
        runs = group.rows[row["agent"]].runs
        name = escape(row["agent"])
        if link_depth is not None:
            name = f'<a href="{"../" * link_depth}{group.agent_page(row["agent"])}">{name}</a>'
        cells = [f'<td data-v="{rank}">{rank}</td>', f'<td class="text">{name}</td>']
        cells += [f'<td data-v="{len(runs)}">{len(runs)}</td>'] if grouped else []
        failed = row["num_tokens"] - row["num_valid"]
        cells += [
            f'<td data-v="{row["num_tokens"]}">{row["num_tokens"]}</td>',
            f'<td data-v="{failed}">{failed}</td>',
        ]
        cells += [_metric_td(row["metrics"][name], bold=name == "pdms") for name in TABLE_METRICS]
        cells += [_mode_tds(row["modes"])] if with_modes else []
        scorers = sorted({f"{(r.summary.get('scorer') or {}).get('profile', '')}" for r in runs})
        cells.append(f'<td class="text nowrap">{escape(", ".join(scorers))}</td>')
        body.append(f'<tr data-rank="{rank}">{"".join(cells)}</tr>')
    return (
        f'<div class="wide"><table class="sortable"><thead><tr>{head}</tr></thead>\n<tbody>\n'
        + "\n".join(body)
        + "\n</tbody></table></div>"
    )


def _bootstrap_note(table: dict[str, Any]) -> str:
    settings = table["bootstrap"]
    text = (
        f"Scores ×100: mean over valid tokens, [{settings['level']:.0%} {settings['method']}, "
        f"{settings['resamples']:,} resamples, seed {settings['seed']}]"
    )
    if table["seeds_group_by"] is not None:
        text += "; ± standard deviation of the mean over training seeds"
    if any(row["modes"] is not None for row in table["rows"]):
        text += (
            "; K modes: oracle PDMS is the best of K per token, mode-mean the mean over the K, driven = best the "
            "share of tokens where the driven plan scores as high as the best mode"
        )
    return f"<p>{escape(text)}.</p>" + "".join(
        f'<p class="warning">Note: {escape(n)}.</p>' for n in table["notes"]
    )


def _explanation_items(run: RunResult, row: dict[str, Any]) -> tuple[list[tuple[str, str]], list[str]]:
    """The scorer's explanations of a row: ``(term, text)`` of its terms below 1 (or not a sub-score),
    from the ``explanation`` column; and ``name: value`` of its other explanation columns."""
    terms = []
    for item in str(row.get(EXPLANATION_COLUMN) or "").split(EXPLANATION_SEPARATOR):
        term, _, text = item.partition(": ")
        value = row.get(term)
        if item and not (term in SUB_SCORES and value is not None and value >= 1.0):
            terms.append((term, text))
    details = [
        f"{column}: {readable(row[column])}"
        for column in run.explanation_columns
        if column != EXPLANATION_COLUMN and row.get(column) not in (None, "")
    ]
    return terms, details


def _explanation_html(run: RunResult, row: dict[str, Any], with_details: bool) -> str:
    terms, details = _explanation_items(run, row)
    items = [f"<li><b>{escape(SHORT_NAMES.get(t, t))}</b>: {escape(text)}</li>" for t, text in terms]
    items += [f"<li>{escape(d)}</li>" for d in details] if with_details else []
    return f'<ul class="explain">{"".join(items)}</ul>' if items else ""


def _score_tds(row: dict[str, Any]) -> str:
    cells = [f"<td><b>{x100(row.get('score'))}</b></td>"]
    for name in SUB_SCORES:
        value = row.get(name)
        bad = ' class="bad"' if value is not None and value < 1.0 else ""
        cells.append(f"<td{bad}>{x100(value)}</td>")
    return "".join(cells)


def _score_head(first: str) -> str:
    return f"<tr><th>{first}</th><th>PDMS</th>" + "".join(f"<th>{SHORT_NAMES[n]}</th>" for n in SUB_SCORES)


def _token_link(token: str, token_pages: dict[str, str], depth: int) -> str:
    page = token_pages.get(token)
    return f'<a href="{"../" * depth}{page}">{escape(token)}</a>' if page else escape(token)


def _explanation_kind(text: str) -> str:
    """An explanation with its numbers and object ids blanked: what tokens' failures have in common."""
    return re.sub(r"\d+(\.\d+)?", "#", text)


def _failure_reasons(row: AgentRow) -> str:
    errors: dict[str, list[str]] = {}
    below: Counter[str] = Counter()
    kinds: dict[str, Counter[str]] = {}
    for run in row.runs:
        for token_row in run.rows:
            if not token_row.get("valid"):
                errors.setdefault(
                    str(token_row.get(results.ERROR_COLUMN) or "no reason recorded"), []
                ).append(token_row["token"])
                continue
            for name in SUB_SCORES:
                if token_row.get(name) is not None and token_row[name] < 1.0:
                    below[name] += 1
            for term, text in _explanation_items(run, token_row)[0]:
                kinds.setdefault(term, Counter())[_explanation_kind(text)] += 1
    parts = ["<h2>Failure reasons</h2>"]
    if errors:
        lines = [
            f"<tr><td>{escape(message)}</td><td>{len(tokens)}</td>"
            f'<td class="text">{escape(", ".join(tokens[:3]))}</td></tr>'
            for message, tokens in sorted(errors.items(), key=lambda item: (-len(item[1]), item[0]))
        ]
        parts.append(
            "<h3>Invalid tokens (scored 0, listed in scores.csv's error column)</h3><table>"
            f"<tr><th>error</th><th>tokens</th><th>e.g.</th></tr>{''.join(lines)}</table>"
        )
    else:
        parts.append("<p>No invalid tokens.</p>")
    total = sum(len(run.rows) for run in row.runs)
    lines = []
    for name in SUB_SCORES:
        common = kinds.get(name, Counter()).most_common(2)
        explained = "; ".join(f"{escape(kind)} ({count})" for kind, count in common)
        lines.append(
            f'<tr><td>{escape(SHORT_NAMES[name])}</td><td>{below[name]}</td><td class="text">{explained}</td></tr>'
        )
    parts.append(
        f"<h3>Terms below 1 (of {total} token rows)</h3><table><tr><th>term</th><th>tokens below 1</th>"
        f'<th class="text">most common explanations</th></tr>{"".join(lines)}</table>'
    )
    return "\n".join(parts)


def _histograms(values: dict[str, list[float]]) -> str:
    """One small histogram (10 bins over [0, 1]) per metric, drawn with CSS: no picture to render."""
    parts = []
    for name, metric_values in values.items():
        counts = [0] * HISTOGRAM_BINS
        for value in metric_values:
            counts[min(int(value * HISTOGRAM_BINS), HISTOGRAM_BINS - 1)] += 1
        tallest = max(counts) or 1
        bars = "".join(
            f'<span style="height:{100 * count / tallest:.0f}%" title="{i / HISTOGRAM_BINS:.1f}–'
            f'{(i + 1) / HISTOGRAM_BINS:.1f}: {count} tokens"></span>'
            for i, count in enumerate(counts)
        )
        parts.append(
            f'<figure class="hist"><div>{bars}</div><figcaption>{escape(SHORT_NAMES[name])} '
            f"(0 to 1, {len(metric_values)} tokens)</figcaption></figure>"
        )
    return f'<div class="hists">{"".join(parts)}</div>'


def _agent_page(group: _Group, row: AgentRow, token_pages: dict[str, str]) -> str:
    parts = [
        f"<h1>{escape(row.label)}</h1>",
        f"<p>{escape(split_heading(row.runs, group.fingerprint, group.status))}</p>",
    ]
    runs = "".join(
        f"<li>{escape(run.path)} (seed {escape(run.summary.get('seed'))}, checkpoint sha256 "
        f"{escape(run.summary.get('checkpoint_sha256') or 'none')})</li>"
        for run in row.runs
    )
    parts.append(f"<ul>{runs}</ul>")
    parts.append(_agent_table(group, None, only=row.label))
    values = {
        name: list(row.token_values(results.METRIC_COLUMNS[name]).values()) for name in ("pdms", *SUB_SCORES)
    }
    parts.append(f"<h2>Per-token scores</h2>{_histograms(values)}")
    scores = row.token_values("score")
    worst = sorted(scores, key=lambda t: (scores[t], t))[:WORST_TOKENS]
    first = row.runs[0]
    lines = []
    for token in worst:
        token_row = first.row(token) or {}
        lines.append(
            f"<tr><td>{_token_link(token, token_pages, 1)}</td>{_score_tds({**token_row, 'score': scores[token]})}"
            f'<td class="explain">{_explanation_html(first, token_row, with_details=False)}</td></tr>'
        )
    source = f" (explanations of {escape(first.path)})" if len(row.runs) > 1 else ""
    parts.append(
        f"<h2>Worst {len(worst)} tokens{source}</h2><table>{_score_head('token')}"
        '<th class="text">terms below 1</th></tr>'
        f"{''.join(lines)}</table>"
    )
    parts.append(_failure_reasons(row))
    return _page(row.label, "\n".join(parts), depth=1)


def _token_page(
    token: str,
    runs: Sequence[RunResult],
    labels: Sequence[str],
    agent_pages: dict[int, str],
    scene,
    figures: bool,
) -> tuple[str, bytes]:
    parts = [f"<h1>{escape(token)}</h1>"]
    image = b""
    plans = {label: run.plans[token] for run, label in zip(runs, labels, strict=True) if token in run.plans}
    human = scene.future_trajectory() if scene is not None else None
    if figures and (plans or human is not None):
        image = plots.plans_figure(token, plans, scene, human)
        note = "" if scene is not None else f"<p>{escape(SCENE_LESS_NOTE)}</p>"
        parts.append(
            f'<img class="bev" alt="bird\'s-eye view of {escape(token)}" src="{slug(token)}.png">{note}'
            "<p>Driven plans in the ego frame (x forward up, y left); runs do not store the simulated "
            "states, so the plans are drawn as planned.</p>"
        )
    lines = []
    for run, label in zip(runs, labels, strict=True):
        row = run.row(token)
        if row is None:
            continue
        name = (
            f'<a href="../{agent_pages[id(run)]}">{escape(label)}</a>'
            if id(run) in agent_pages
            else escape(label)
        )
        if not row.get("valid"):
            lines.append(
                f'<tr><td>{name}</td><td class="invalid" colspan="{len(SUB_SCORES) + 2}">invalid: '
                f"{escape(row.get(results.ERROR_COLUMN, ''))}</td></tr>"
            )
            continue
        lines.append(
            f'<tr><td>{name}</td>{_score_tds(row)}<td class="explain">'
            f"{_explanation_html(run, row, with_details=True)}</td></tr>"
        )
    parts.append(
        f"<h2>Scores ×100</h2><table>{_score_head('run')}"
        '<th class="text">the scorer\'s explanations</th></tr>'
        f"{''.join(lines)}</table>"
    )
    return _page(token, "\n".join(parts), depth=1), image


def chosen_tokens(runs: Sequence[RunResult], count: int, asked: Sequence[str] = ()) -> list[str]:
    """The tokens that get pages: ``asked`` first, then the ``count`` most contested (largest spread of
    the runs' scores), ties broken by the lowest mean score (invalid tokens first), so that a single run
    gets its worst tokens."""
    tokens = sorted({r["token"] for run in runs for r in run.rows})
    known = set(tokens)
    for token in asked:
        if token not in known:
            raise InputError(f"--token {token!r}: no run scored this token")

    def mean_score(token: str) -> float:
        scores = [(run.row(token) or {}).get("score") for run in runs]
        valid = [s for s in scores if s is not None]
        return math.fsum(valid) / len(valid) if valid else -1.0

    ranked = sorted(tokens, key=lambda t: (-disagreement(t, runs), mean_score(t), t))[:count]
    return list(dict.fromkeys([*asked, *ranked]))


def build_site(
    runs: Sequence[RunResult],
    out_dir: Path,
    title: str = "navsim-lite leaderboard",
    scene_of: Callable[[str], Any] | None = None,
    seeds_group_by: str | None = None,
    token_pages: int = DEFAULT_TOKEN_PAGES,
    tokens: Sequence[str] = (),
    figures: bool = True,
) -> Path:
    """Write the site into ``out_dir``; returns its index.html. ``scene_of(token)`` gives a token's `Scene`
    (or None) for the token pages' pictures; ``figures=False`` writes no pictures (fast)."""
    out_dir = Path(out_dir)
    groups = _groups(runs, seeds_group_by)
    chosen = chosen_tokens(runs, token_pages, tokens)
    token_files = {token: f"tokens/{slug(token)}.html" for token in chosen}
    atomic_write_text(out_dir / "assets" / "style.css", STYLE + SITE_STYLE)
    agent_pages: dict[int, str] = {}  # id(run) -> its row's page
    for group in groups:
        for label, row in group.rows.items():
            atomic_write_text(out_dir / group.agent_page(label), _agent_page(group, row, token_files))
            agent_pages.update({id(run): group.agent_page(label) for run in row.runs})
    labels = run_labels(runs)
    for token in chosen:
        scene = scene_of(token) if scene_of is not None else None
        page, image = _token_page(token, runs, labels, agent_pages, scene, figures)
        atomic_write_text(out_dir / token_files[token], page)
        if image:
            atomic_write_bytes(out_dir / "tokens" / f"{slug(token)}.png", image)
    parts = [f"<h1>{escape(title)}</h1>"]
    for group in groups:
        status = f' class="{group.status}"' if group.status != "canonical" else ""
        parts += [
            f'<h2 class="split"><span{status}>{escape(split_heading(group.runs, group.fingerprint, group.status))}'
            "</span></h2>",
            _agent_table(group, link_depth=0),
            _bootstrap_note(group.table),
        ]
        rows = group.table["rows"]
        if figures and len(rows) > 1:  # one agent's bars say no more than its table row
            bars = plots.metrics_bars(
                [r["agent"] for r in rows], [{n: r["metrics"][n]["mean"] for n in r["metrics"]} for r in rows]
            )
            atomic_write_bytes(out_dir / "assets" / f"metrics-{group.number}.png", bars)
            parts.append(f'<img alt="metrics per agent" src="assets/metrics-{group.number}.png">')
    links = "".join(
        f"<li>{_token_link(t, token_files, 0)} (PDMS ×100 of the runs: "
        f"{', '.join(x100((run.row(t) or {}).get('score')) for run in runs)})</li>"
        for t in chosen
    )
    parts.append(
        f"<h2>Token pages ({len(chosen)}: asked, then where the runs differ most, then the worst)</h2>"
        f"<ul>{links}</ul>"
    )
    index = out_dir / "index.html"
    atomic_write_text(index, _page(title, "\n".join(parts), depth=0, script=SORT_SCRIPT))
    return index


__all__ = ["DEFAULT_TOKEN_PAGES", "build_site", "chosen_tokens", "markdown_tables", "slug", "split_status"]
