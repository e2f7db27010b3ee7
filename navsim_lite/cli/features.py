"""``navsim-lite features build``: fill the feature cache of a split ahead of training or evaluation."""

from __future__ import annotations

from pathlib import Path

import typer

from navsim_lite.cli.app import BUILT_IN_SCENES, app

features_app = typer.Typer(help="Build the feature cache of the learned agents.", no_args_is_help=True)
app.add_typer(features_app, name="features")


@features_app.command("build")
def build(
    split: str = typer.Option(..., "--split", help="split of the scene folder whose tokens to build"),
    scenes: Path = typer.Option(None, "--scenes", help=f"scene folder ({BUILT_IN_SCENES})"),
    workers: int = typer.Option(1, "--workers", min=1, help="processes; work is split by log"),
    cache: Path = typer.Option(
        None, "--cache", help="feature cache folder (default: $NAVSIM_LITE_CACHE/features)"
    ),
    agent: str = typer.Option(
        None,
        "--agent",
        help="build this agent's feature and target builders (default: the shared perception builders)",
    ),
) -> None:
    """Compute the features and targets of every token of a split into the feature cache. Resumes:
    tokens already in the cache are kept, only the missing ones are built."""
    from navsim_lite.evaluation.sources import SceneDirSource
    from navsim_lite.progress import counting_progress
    from navsim_lite.training.feature_cache import FeatureCache, shared_builders

    if agent is None:
        builders = shared_builders()
    else:
        from navsim_lite.registry import AgentSpec

        built_agent = AgentSpec(agent).build(initialize=False)  # builders need no weights
        builders = [*built_agent.feature_builders(), *built_agent.target_builders()]
        if not builders:
            from navsim_lite.errors import InputError

            raise InputError(f"--agent {agent}: the agent has no feature or target builders")
    source = SceneDirSource(scenes, split)
    tokens = source.tokens()
    feature_cache = FeatureCache(cache)
    with counting_progress("tokens") as progress:
        task = progress.add_task(f"features {split}", total=len(tokens))
        report = feature_cache.build(builders, source, tokens, workers, lambda: progress.advance(task))
    typer.echo(
        f"{feature_cache.root}: {report.tokens} tokens of {split} ({', '.join(b.name for b in builders)}): "
        f"{report.built} built, {report.kept} kept, {report.bytes / 1e6:.1f} MB, {report.seconds:.1f} s"
    )
