"""``navsim-lite scenes import FORMAT FILES... --out DIR`` and ``navsim-lite scenes real --out DIR``."""

from __future__ import annotations

from pathlib import Path

import typer

from navsim_lite.cli.app import scenes_app


def _run_with_progress(total: int, run):
    """Run ``run(on_file_done)`` under a rich progress bar of ``total`` files."""
    from navsim_lite.progress import counting_progress

    with counting_progress(remaining=False, transient=True) as progress:
        task = progress.add_task("importing", total=total)

        def done(record) -> None:
            progress.update(task, advance=1, description=f"imported {record.file}")

        return run(done)


def _print_summaries(summaries) -> None:
    from rich.console import Console
    from rich.table import Table

    table = Table(
        "split",
        "files",
        "logs",
        "tokens",
        "dropped (reason: count)",
        "human off drivable",
        "human overlaps (at fault)",
        "s / file",
    )
    for summary in summaries:
        files = summary.files
        seconds = sum(f.seconds for f in files) / max(len(files), 1)
        dropped = ", ".join(f"{reason}: {count}" for reason, count in sorted(summary.dropped.items())) or "-"
        table.add_row(
            summary.split,
            str(len(files)),
            str(summary.num_logs),
            str(len(summary.tokens)),
            dropped,
            str(sum(len(f.human_off_drivable) for f in files)),
            f"{sum(len(f.human_overlapping) for f in files)} ({sum(len(f.human_at_fault) for f in files)})",
            f"{seconds:.2f}",
        )
    Console(markup=False).print(table)


@scenes_app.command("import")
def import_command(
    format_name: str = typer.Argument(..., metavar="FORMAT", help="commonroad, scenarionet or openscene"),
    files: list[Path] = typer.Argument(..., help="source files"),
    out: Path = typer.Option(..., "--out", help="scene set folder (logs + index.json)"),
    split: str = typer.Option("imported", "--split", help="split name for the surviving tokens"),
    max_egos: int = typer.Option(
        None, "--max-egos", min=1, help="at most this many egos per file (CommonRoad)"
    ),
    workers: int = typer.Option(1, "--workers", min=1, help="files converted in parallel"),
    keep_uncovered: bool = typer.Option(
        False,
        "--keep-uncovered",
        help="also write logs none of whose tokens the map covers (replay, sensors)",
    ),
    sensors: bool = typer.Option(False, "--sensors", help="render camera and LiDAR frames into the logs"),
) -> None:
    """Convert recorded traffic into .mcap logs; tokens whose future leaves the map are dropped and counted."""
    from navsim_lite.scenes.importers import importer
    from navsim_lite.scenes.real import import_files

    importer(format_name)  # unknown formats fail before any work
    summary = _run_with_progress(
        len(files),
        lambda done: import_files(
            format_name, files, out, split, max_egos, workers, done, keep_uncovered, sensors
        ),
    )
    _print_summaries([summary])


@scenes_app.command("real")
def real_command(
    out: Path = typer.Option(
        ..., "--out", help="scene set folder for the real-ngsim and real-nuscenes splits"
    ),
    data: Path = typer.Option(
        None, "--data", help="real data folder (default: ../shared/data beside the checkout)"
    ),
    max_egos: int = typer.Option(
        None, "--max-egos", min=1, help="at most this many egos per CommonRoad file"
    ),
    workers: int = typer.Option(2, "--workers", min=1, help="files converted in parallel"),
) -> None:
    """Build the real test splits (real-ngsim, real-nuscenes) from the shared real data."""
    from navsim_lite.scenes.real import build_real, default_data_dir, real_sources

    data_dir = data or default_data_dir()
    total = sum(len(files) for _, files in real_sources(data_dir).values())
    summaries = _run_with_progress(total, lambda done: build_real(out, data_dir, max_egos, workers, done))
    _print_summaries(summaries.values())
