"""``navsim-lite eval``, ``navsim-lite train`` and ``navsim-lite agents``."""

from __future__ import annotations

from pathlib import Path

import typer

from navsim_lite.cli.app import BUILT_IN_SCENES, app


def _agent_spec(
    agent: str, overrides: list[str] | None, checkpoint: Path | None, feature_cache: Path | None = None
):
    from navsim_lite.registry import AgentSpec, parse_overrides

    return AgentSpec(agent, parse_overrides(overrides or []), checkpoint, feature_cache)


def _default_out(kind: str, agent: str) -> Path:
    import time

    safe = "".join(c if c.isalnum() or c in "-_" else "_" for c in agent)
    return Path("runs") / f"{kind}-{safe}-{time.strftime('%Y%m%d-%H%M%S')}"


@app.command("agents")
def agents_command() -> None:
    """List the agents that --agent can name (built-ins and installed plugins)."""
    from navsim_lite.registry import describe_agents

    typer.echo(describe_agents())


# below this many tokens a worker pool costs more (spawning, loading the agent) than it saves
AUTO_WORKERS_TOKENS = 256


@app.command("eval")
def eval_command(
    agent: str = typer.Option(None, "--agent", help="agent name, or package.module:ClassName; omit to list"),
    split: str = typer.Option(
        None,
        "--split",
        help="split of the folder's index (default: test, the canonical test split without --scenes; "
        "mini: a quick look at the bundled 4 logs); refused where the folder has no such split",
    ),
    scenes: Path = typer.Option(None, "--scenes", help=f"folder of .mcap logs ({BUILT_IN_SCENES})"),
    out: Path = typer.Option(None, "--out", help="run folder (default: runs/eval-AGENT-TIME)"),
    workers: int = typer.Option(
        None,
        "--workers",
        min=1,
        help=f"parallel workers (default: one per CPU from {AUTO_WORKERS_TOKENS} tokens on, else 1; the "
        "scores do not depend on it)",
    ),
    backend: str = typer.Option("local", "--backend", help="local (processes) or ray"),
    resume: bool = typer.Option(False, "--resume", help="continue an interrupted run in --out"),
    seed: int = typer.Option(0, "--seed", help="run seed; each token's seed is derived from it"),
    overrides: list[str] = typer.Option(None, "--set", help="agent config override key=value (repeatable)"),
    checkpoint: Path = typer.Option(None, "--checkpoint", help="weights for a learned agent"),
    cache: Path = typer.Option(
        None,
        "--cache",
        help="metric cache folder, built on demand (default: $NAVSIM_LITE_CACHE/metric_cache)",
    ),
    profile: str = typer.Option(
        "navsim-v1.1",
        "--profile",
        help="navsim-v1.1 (PDMS, official numerics), corrected (PDMS, the simulator's quirks fixed) or "
        "navsim-v2 (EPDMS: + traffic lights, lane keeping, history and extended comfort, human filter)",
    ),
    chunk_size: int = typer.Option(
        16, "--chunk-size", min=1, help="tokens per agent batch and per part file"
    ),
    limit: int = typer.Option(None, "--limit", min=1, help="evaluate only the first N tokens"),
    feature_cache: Path = typer.Option(
        None,
        "--feature-cache",
        help="read a learned agent's features from this feature cache (navsim-lite features build) "
        "instead of rendering the sensors; the scores are the same",
    ),
    token_timeout: float = typer.Option(
        None,
        "--token-timeout",
        help="seconds a chunk may take per token (default 60); past that its worker is stopped and the "
        "chunk's tokens are failed",
    ),
    report: bool = typer.Option(
        True,
        "--report/--no-report",
        help="end with the run's own leaderboard site in OUT/report/ (a few token pages; not for EPDMS)",
    ),
    progress: bool = typer.Option(True, "--progress/--no-progress"),
) -> None:
    """Score an agent on every token of a scene folder: writes scores.csv and summary.json, and the run's
    report (OUT/report/index.html)."""
    from navsim_lite.errors import InputError
    from navsim_lite.evaluation import EvaluationConfig, evaluate
    from navsim_lite.evaluation.scoring import default_scorer_factory, scoring_profile
    from navsim_lite.evaluation.sources import SceneDirSource
    from navsim_lite.registry import describe_agents

    if agent is None:
        typer.echo(describe_agents())
        typer.echo("choose one with --agent NAME")
        return
    spec = _agent_spec(agent, overrides, checkpoint, feature_cache)
    spec.config()  # an unknown agent or a bad --set fails here, before scenes are opened
    scoring_profile(profile)  # and an unknown profile
    source = SceneDirSource(scenes, split)
    source.resolved_split()  # a split the folder does not have fails before any work
    if workers is None:
        from navsim_lite.evaluation.pool import usable_cpus

        scored = len(source.tokens()) if limit is None else min(limit, len(source.tokens()))
        workers = usable_cpus() if scored >= AUTO_WORKERS_TOKENS else 1
    out_dir = out if out is not None else _default_out("eval", agent)
    config = EvaluationConfig(
        agent=spec,
        source=source,
        scorer_factory=default_scorer_factory(source, cache, profile),
        out_dir=out_dir,
        seed=seed,
        workers=workers,
        backend=backend,
        resume=resume,
        chunk_size=chunk_size,
        progress=progress,
        limit=limit,
        **({} if token_timeout is None else {"token_timeout_s": token_timeout}),
        isolate=True,  # the agent is foreign code: its crash or hang costs its chunk, not the run
    )
    summary = evaluate(config)
    selection = source.token_selection()
    if limit is not None:
        selection = f"the first {limit} tokens of {selection}"
    else:  # a --limit subset is never the canonical split: no label for it
        selection += _canonical_label(summary)
    typer.echo(eval_result_lines(summary, selection, out_dir))
    if report and "pdms" in summary["metrics"]:  # the site shows PDMS runs only
        typer.echo(f"  {'report':<13}{_run_report(out_dir, scenes)}")
    if summary["num_failed"] == summary["num_scenes"]:
        raise InputError(f"every token failed; the reasons are in {out_dir / 'scores.csv'}'s error column")


def _canonical_label(summary: dict) -> str:
    """`` (canonical)`` for the canonical split; `` (custom: ...)`` for a split named like one that is not."""
    from navsim_lite.scenes.canonical import CANONICAL_SPLITS

    if summary.get("split_canonical"):
        return " (canonical)"
    if summary.get("split") in CANONICAL_SPLITS:
        return f" (custom: not the canonical {summary['split']} split, fingerprint {summary.get('split_fingerprint')})"
    return ""


EVAL_REPORT_DIR = "report"
EVAL_REPORT_TOKEN_PAGES = 3  # eval is timed: its report draws a few pictures only


def _run_report(out_dir: Path, scenes: Path | None) -> Path:
    """The one-run site of a finished eval, in OUT/report/."""
    from navsim_lite.leaderboard import load_run
    from navsim_lite.leaderboard.site import build_site

    run = load_run(out_dir)
    return build_site(
        [run],
        out_dir / EVAL_REPORT_DIR,
        f"navsim-lite eval: {run.agent}",
        _scene_lookup(run, scenes),
        token_pages=EVAL_REPORT_TOKEN_PAGES,
    )


def eval_result_lines(summary: dict, token_selection: str, out_dir: Path) -> str:
    """What eval prints at the end: the score and its sub-scores, which tokens and how many, the files."""
    from navsim_lite.evaluation import results

    def number(value) -> str:
        return "n/a" if value is None else f"{value:.4f}"

    metrics = dict(summary["metrics"])
    score_name = "epdms" if "epdms" in metrics else "pdms"
    score = metrics.pop(score_name)
    valid = summary["num_scenes"] - summary["num_failed"]
    failed = f", {summary['num_failed']} failed" if summary["num_failed"] else ""
    return "\n".join(
        [
            f"{summary['agent']}: {score_name.upper()} {number(score)} on {token_selection} of "
            f"{summary['scenes']}: {valid} of {summary['num_scenes']} tokens scored{failed}",
            "  "
            + "  ".join(f"{results.SHORT_NAMES[name]} {number(value)}" for name, value in metrics.items()),
            f"  {results.SCORES_FILE:<13}{out_dir / results.SCORES_FILE}",
            f"  {results.SUMMARY_FILE:<13}{out_dir / results.SUMMARY_FILE}",
        ]
    )


@app.command("train")
def train_command(
    agent: str = typer.Option(..., "--agent", help="agent name, or package.module:ClassName"),
    split: str = typer.Option("train", "--split", help="split to train on"),
    val_split: str = typer.Option(
        None,
        "--val-split",
        help="split validated after every epoch (default: val where the folder has it; none: no validation)",
    ),
    epochs: int = typer.Option(10, "--epochs"),
    seed: int = typer.Option(
        0, "--seed", help="seeds the model initialisation, the data order and the training noise"
    ),
    out: Path = typer.Option(None, "--out", help="run folder (default: runs/train-AGENT-TIME)"),
    resume: bool = typer.Option(
        False, "--resume", help="continue the interrupted run in --out from its last.pt"
    ),
    scenes: Path = typer.Option(None, "--scenes", help=f"folder of .mcap logs ({BUILT_IN_SCENES})"),
    feature_cache: Path = typer.Option(
        None, "--feature-cache", help="feature/target cache folder (default: the feature cache's own)"
    ),
    train_fraction: float = typer.Option(
        1.0, "--train-fraction", help="train on this seeded share of the split's tokens (learning curves)"
    ),
    val_tokens: int = typer.Option(
        None,
        "--val-tokens",
        min=0,
        help="validate on a fixed subset of this many val tokens (default 0: the whole val split)",
    ),
    metric_cache: Path = typer.Option(
        None, "--metric-cache", help="metric cache for validation (default: $NAVSIM_LITE_CACHE/metric_cache)"
    ),
    batch_size: int = typer.Option(None, "--batch-size", help="global batch (default: the protocol's 32)"),
    threads: int = typer.Option(1, "--threads", min=1, help="torch.set_num_threads per process"),
    overrides: list[str] = typer.Option(None, "--set", help="agent config override key=value (repeatable)"),
    checkpoint: Path = typer.Option(None, "--checkpoint", help="start a fresh run from these weights"),
    progress: bool = typer.Option(True, "--progress/--no-progress"),
) -> None:
    """Train a learned agent under the shared protocol; writes last.pt, best.pt, checkpoint.pt, train.json and
    train.png into --out. Under torchrun (--nproc-per-node N) the global batch is split across the ranks."""
    from navsim_lite.evaluation.sources import SceneDirSource
    from navsim_lite.training.loop import TrainingConfig, train
    from navsim_lite.training.protocol import PROTOCOL
    from navsim_lite.training.validation import DEFAULT_VAL_TOKENS

    spec = _agent_spec(agent, overrides, checkpoint)
    spec.config()
    if out is None and resume:
        from navsim_lite.errors import InputError

        raise InputError("--resume: name the run folder to continue with --out")
    source = SceneDirSource(scenes, split)
    source.resolved_split()  # an unknown split fails here, before any work
    out_dir = out if out is not None else _default_out("train", agent)
    log = train(
        TrainingConfig(
            agent=spec,
            source=source,
            out_dir=out_dir,
            val_source=_val_source(scenes, source, val_split),
            epochs=epochs,
            seed=seed,
            train_fraction=train_fraction,
            batch_size=batch_size if batch_size is not None else PROTOCOL.batch_size,
            val_tokens=val_tokens if val_tokens is not None else DEFAULT_VAL_TOKENS,
            feature_cache=feature_cache,
            metric_cache=metric_cache,
            resume=resume,
            threads=threads,
            progress=progress,
        )
    )
    if not log:  # a torchrun rank other than 0: rank 0 reports
        return
    final = log["history"][-1]
    val = final.get("val")
    typer.echo(
        f"{log['agent']}: {log['train']['num_tokens']} samples, {log['epochs_done']} epochs, final loss "
        f"{final['train_loss']['loss']:.4f}"
        + (f", val PDMS {val['pdms']:.4f} (best {log['best']['val']['pdms']:.4f})" if val else "")
        + f" -> {log['files']['checkpoint']}"
    )


def _val_source(scenes: Path | None, train_source, val_split: str | None):
    """The val split's source: --val-split (none: no validation), else val where the folder has it."""
    from navsim_lite.evaluation.sources import SceneDirSource

    if val_split is not None:
        if val_split.lower() == "none":
            return None
        source = SceneDirSource(scenes, val_split)
        source.resolved_split()  # a folder without that split fails here
        return source
    from navsim_lite.io import SceneSet
    from navsim_lite.scenes.canonical import CANONICAL_SPLITS

    if scenes is None and train_source.split in CANONICAL_SPLITS:
        return SceneDirSource(None, "val")  # the canonical val split beside the canonical train split
    return SceneDirSource(scenes, "val") if "val" in SceneSet(train_source.scene_dir).splits() else None


DEFAULT_SITE = Path("leaderboard-site")


@app.command("leaderboard")
def leaderboard_command(
    run_dirs: list[Path] = typer.Argument(..., help="run folders written by navsim-lite eval"),
    out: Path = typer.Option(
        DEFAULT_SITE,
        "--out",
        help="folder of the static site (index.html, agents/, tokens/, assets/); a path ending in .html "
        "writes the older single self-contained page instead (no intervals, no sorting)",
    ),
    title: str = typer.Option("navsim-lite leaderboard", "--title"),
    seeds_group_by: str = typer.Option(
        None,
        "--seeds-group-by",
        help="agent: one row per agent over its runs that differ only in training seed (mean ± std)",
    ),
    token_pages: int = typer.Option(
        20, "--token-pages", min=0, help="pages for the N most contested (then worst) tokens"
    ),
    tokens: list[str] = typer.Option(
        None, "--token", help="also a page for this token (repeatable); with --rerun, the token to record"
    ),
    markdown: bool = typer.Option(
        False,
        "--markdown",
        help="print the markdown table the README shows (one per split fingerprint) and write nothing",
    ),
    rerun: Path = typer.Option(None, "--rerun", help="also write a rerun recording (.rrd) of one token"),
    scenes: Path = typer.Option(
        None, "--scenes", help="scene folder of the runs (default: from summary.json)"
    ),
) -> None:
    """Compare runs: a static site that works offline and from file:// (a sortable table per split
    fingerprint with 95 % bootstrap intervals, per-agent and per-token pages), optionally a rerun
    recording of one token with every run's plan."""
    from navsim_lite.leaderboard import load_runs, site

    runs = load_runs(run_dirs)
    if markdown:
        typer.echo(site.markdown_tables(runs, seeds_group_by), nl=False)
        return
    if out.suffix == ".html":
        from navsim_lite.leaderboard.report import write_report

        write_report(runs, out, title, _scene_lookup(runs[0], scenes))
        typer.echo(f"{len(runs)} runs -> {out} (a single page; name a folder for the site)")
    else:
        index = site.build_site(
            runs, out, title, _scene_lookup(runs[0], scenes), seeds_group_by, token_pages, tokens or ()
        )
        typer.echo(f"{len(runs)} runs -> {index}")
    if rerun is not None:
        from navsim_lite.leaderboard.recording import RunTrace, record_token
        from navsim_lite.leaderboard.report import most_contested_token, run_labels

        chosen = tokens[0] if tokens else most_contested_token(runs)
        source = _run_scene_source(runs[0], scenes)
        plans = {
            label: run.plans[chosen]
            for run, label in zip(runs, run_labels(runs), strict=True)
            if chosen in run.plans
        }
        record_token(source.scene(chosen), [RunTrace(label, poses) for label, poses in plans.items()], rerun)
        typer.echo(f"token {chosen} -> {rerun}")


def _scene_lookup(run, scenes: Path | None):
    """token -> Scene of the runs' scene folder, for the report's plan pictures; None where the folder is
    not available (the pictures then show the plans alone)."""
    from navsim_lite.errors import InputError

    try:
        source = _run_scene_source(run, scenes)
    except InputError:
        return None

    def scene_of(token: str):
        try:
            return source.scene(token)
        except (InputError, KeyError):
            return None

    return scene_of


def _run_scene_source(run, scenes: Path | None):
    from navsim_lite.errors import InputError
    from navsim_lite.evaluation.sources import SceneDirSource

    if scenes is not None:
        return SceneDirSource(scenes)
    if run.summary.get("default_scenes"):
        return SceneDirSource(None, run.summary.get("split"))
    recorded = run.summary.get("scenes")
    if not recorded or not Path(recorded).is_dir():
        raise InputError(f"{run.path}: its scene folder {recorded!r} is not available; pass --scenes DIR")
    return SceneDirSource(Path(recorded))
