"""``navsim-lite report table``: the headline table of run folders with confidence intervals, as markdown
(what the README's tables are pasted from) or JSON; ``navsim-lite compare``: two runs token by token."""

from __future__ import annotations

from pathlib import Path

import typer

from navsim_lite.cli.app import BUILT_IN_SCENES, app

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


@app.command("compare")
def compare_command(
    run_a: Path = typer.Argument(..., help="run folder A (written by navsim-lite eval)"),
    run_b: Path = typer.Argument(..., help="run folder B, scored on the same split and tokens"),
    top: int = typer.Option(10, "--top", min=0, help="list the N tokens where the PDMS differs most"),
    output_format: str = typer.Option("markdown", "--format", help="markdown or json"),
) -> None:
    """A - B token by token: the mean paired difference of PDMS and of each sub-score x 100 with its 95 %
    percentile-bootstrap interval over tokens (2,000 resamples, seed 0) and a two-sided p-value from a
    sign-flip permutation test (2,000 random sign flips of the per-token differences, seed 0), over the
    tokens valid in both; then the --top tokens where the PDMS differs most, with both scores and the
    sub-scores that changed. Refused where the runs have different split fingerprints, scorer profiles or
    token sets."""
    import json

    from navsim_lite.errors import InputError
    from navsim_lite.leaderboard import load_run
    from navsim_lite.leaderboard.compare import compare_runs, render_comparison

    if output_format not in FORMATS:
        raise InputError(f"--format {output_format!r}: expected one of {', '.join(FORMATS)}")
    comparison = compare_runs(load_run(run_a), load_run(run_b), top)
    if output_format == "json":
        typer.echo(json.dumps(comparison, indent=2, allow_nan=False))
    else:
        typer.echo(render_comparison(comparison), nl=False)


@report_app.command("perception")
def perception_command(
    agent: str = typer.Option(..., "--agent", help="a learned agent on the shared perception trunk"),
    split: str = typer.Option("test", "--split"),
    scenes: Path = typer.Option(None, "--scenes", help=f"folder of .mcap logs ({BUILT_IN_SCENES})"),
    checkpoint: Path = typer.Option(None, "--checkpoint", help="weights (default: the shipped checkpoint)"),
    feature_cache: Path = typer.Option(
        None, "--feature-cache", help="feature/target cache folder (default: the feature cache's own)"
    ),
    overrides: list[str] = typer.Option(None, "--set", help="agent config override key=value (repeatable)"),
    out: Path = typer.Option(None, "--out", help="also write the figures to this JSON file"),
) -> None:
    """BEV semantic mIoU (and IoU per class) and vehicle detection recall at 2 m of a learned agent's
    perception heads on a split, from its cached features and targets."""
    import json

    import numpy as np
    import torch

    from navsim_lite.agents.perception.decoder import Perception
    from navsim_lite.errors import InputError
    from navsim_lite.evaluation.results import atomic_write_text
    from navsim_lite.evaluation.sources import SceneDirSource
    from navsim_lite.registry import AgentSpec, parse_overrides
    from navsim_lite.training.dataset import load_split
    from navsim_lite.training.validation import perception_counts

    # the heads are read from the torch network (the ONNX export has the plan only)
    pairs = (*parse_overrides(overrides or []), ("runtime", "torch"))
    learner = AgentSpec(agent, pairs, checkpoint).build()
    perception = getattr(learner.model, "perception", None)
    if not isinstance(perception, Perception):
        raise InputError(
            f"--agent {agent}: is not built on the shared perception trunk (no BEV or box heads)"
        )
    source = SceneDirSource(scenes, split)
    data = load_split(learner, source, source.tokens(), feature_cache)
    counts = perception_counts()
    learner.model.eval()
    with torch.no_grad():
        for start in range(0, len(data), 32):
            features, targets = data.batch(np.arange(start, min(start + 32, len(data))))
            predictions = perception(features)  # the heads do not depend on the planner or its noise
            counts.add(
                {k: v.numpy() for k, v in predictions.items()}, {k: v.numpy() for k, v in targets.items()}
            )
    result = {"agent": agent, "split": source.resolved_split(), "tokens": len(data), **counts.result()}
    if out is not None:
        atomic_write_text(out, json.dumps(result, indent=1))
    ious = ", ".join(f"{name} {iou * 100:.1f}" for name, iou in result["bev_iou"].items())
    typer.echo(
        f"{agent} on {result['split']} ({len(data)} tokens): BEV mIoU {result['bev_miou'] * 100:.1f} ({ious}); "
        f"detection recall at 2 m {result['detection_recall_2m'] * 100:.1f} of {result['vehicles']} vehicles"
    )


@report_app.command("failures")
def failures_command(
    run_dir: Path = typer.Argument(..., help="a run folder written by navsim-lite eval (its scores.csv)"),
    top: int = typer.Option(None, "--top", min=1, help="at most this many reasons per term"),
    out: Path = typer.Option(None, "--out", help="write the tables to this file instead of printing them"),
) -> None:
    """Why an agent fails: for each sub-score below 1, the reason the scorer's explanation gives
    (numbers and object ids taken out), counted over the tokens, and the failures per source."""
    from navsim_lite.evaluation.results import atomic_write_text, read_scores_csv
    from navsim_lite.leaderboard.failures import failure_breakdown, render_breakdown

    text = render_breakdown(failure_breakdown(read_scores_csv(run_dir / "scores.csv")), top)
    if out is None:
        typer.echo(text, nl=False)
    else:
        atomic_write_text(out, text)
        typer.echo(f"failure breakdown -> {out}")
