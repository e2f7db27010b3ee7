"""``navsim-lite report table``: the headline table of run folders with confidence intervals, as markdown
(what the README's tables are pasted from) or JSON."""

from __future__ import annotations

from pathlib import Path

import typer

from navsim_lite.cli.app import app

report_app = typer.Typer(help="Tables of run folders with confidence intervals.", no_args_is_help=True)
app.add_typer(report_app, name="report")

FORMATS = ("markdown", "json")


@report_app.command("table")
def table_command(
    run_dirs: list[Path] = typer.Argument(..., help="run folders written by navsim-lite eval"),
    seeds_group_by: str = typer.Option(
        None,
        "--seeds-group-by",
        help="agent: one row per agent over its runs that differ only in training seed (mean ± std)",
    ),
    output_format: str = typer.Option("markdown", "--format", help="markdown or json"),
    out: Path = typer.Option(None, "--out", help="write the table to this file instead of printing it"),
    paired: tuple[str, str] | None = typer.Option(
        None,
        "--paired",
        help="two row labels A B: bootstrap interval of the per-token PDMS difference A - B",
    ),
) -> None:
    """One row per agent: PDMS and sub-scores x 100 as mean [95 % bootstrap interval over tokens]."""
    import json

    from navsim_lite.errors import InputError
    from navsim_lite.evaluation.results import atomic_write_text
    from navsim_lite.leaderboard import load_runs
    from navsim_lite.leaderboard.table import headline_table, paired_comparison, render_markdown

    if output_format not in FORMATS:
        raise InputError(f"--format {output_format!r}: expected one of {', '.join(FORMATS)}")
    runs = load_runs(run_dirs)
    table = headline_table(runs, seeds_group_by)
    comparison = None if paired is None else paired_comparison(runs, *paired, seeds_group_by)
    if output_format == "json":
        payload = table if comparison is None else {**table, "paired": comparison}
        text = json.dumps(payload, indent=2, allow_nan=False) + "\n"
    else:
        text = render_markdown(table, comparison)
    if out is None:
        typer.echo(text, nl=False)
    else:
        atomic_write_text(out, text)
        typer.echo(f"{len(table['rows'])} rows -> {out}")
