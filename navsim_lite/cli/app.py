"""The Typer applications that the command modules attach their commands to."""

from __future__ import annotations

import typer

app = typer.Typer(
    name="navsim-lite",
    help="NAVSIM-style scoring of end-to-end driving agents: scenes, scorer, agents, leaderboards.",
    no_args_is_help=True,
    pretty_exceptions_enable=False,
    add_completion=False,
    # click's plain help: typer's rich panels label every flag (--resume, --help) with a type "<bool>"
    rich_markup_mode=None,
)
# --scenes left out: what the commands that read a split use
BUILT_IN_SCENES = (
    "default: the built-in scenes of --split: the canonical train, val and test splits (generated into the "
    "user cache on first use), or mini (the bundled 4 logs)"
)
scenes_app = typer.Typer(help="Generate, import, inspect and render scene logs.", no_args_is_help=True)
cache_app = typer.Typer(help="Build and inspect the metric cache.", no_args_is_help=True)
app.add_typer(scenes_app, name="scenes")
app.add_typer(cache_app, name="cache")


@app.callback()
def _global_options(
    debug: bool = typer.Option(
        False, "--debug", help="show the traceback of an unexpected error (allowed anywhere on the line)"
    ),
) -> None:
    """NAVSIM-style scoring of end-to-end driving agents: scenes, scorer, agents, leaderboards."""
    # `navsim_lite.cli.main` takes --debug off the command line wherever it stands; declared here for --help.
