"""``navsim-lite scenes generate|list|info|plot``: synthetic towns and a look at any scene set."""

from __future__ import annotations

from pathlib import Path

import typer

from navsim_lite.cli.app import scenes_app


def _scene_dir(scenes: Path | None) -> Path:
    if scenes is not None:
        return scenes
    from navsim_lite.scenes.default import default_scene_dir

    return default_scene_dir()


@scenes_app.command("generate")
def generate_command(
    split: str = typer.Option(..., "--split", help="mini, train, val or test"),
    out: Path = typer.Option(..., "--out", help="scene-set directory (logs go to OUT/<split>/)"),
    logs: int | None = typer.Option(None, "--logs", help="number of logs (default: the split's size)"),
    seed: int = typer.Option(0, "--seed", help="seed family; splits never share seeds"),
    workers: int = typer.Option(1, "--workers", help="parallel processes (the output does not depend on it)"),
    sensors: bool = typer.Option(False, "--sensors", help="render camera and LiDAR frames into the logs"),
) -> None:
    """Generate synthetic town logs (SUMO traffic, human ego) and the split's token index."""
    from rich.console import Console
    from rich.markup import escape

    from navsim_lite.scenes.splits import generate_split_with_progress

    results, seconds = generate_split_with_progress(
        split, out, num_logs=logs, seed=seed, workers=workers, sensors=sensors
    )
    console = Console()
    for result in results:
        if result.error:
            console.print(f"[yellow]dropped[/yellow] {escape(result.error)}")
    made = sum(r.generated and r.error is None for r in results)
    ok = sum(r.error is None for r in results)
    console.print(
        f"{split}: {ok} logs in {out} ({made} generated, {ok - made} already there) in {seconds:.1f} s"
        + (f", {made / seconds:.2f} logs/s" if made else "")
    )


@scenes_app.command("list")
def list_command(
    scenes: Path | None = typer.Argument(None, help="scene-set directory (default: bundled scenes)"),
) -> None:
    """List the logs and splits of a scene set."""
    from rich.console import Console
    from rich.table import Table

    from navsim_lite.io import SceneSet, read_metadata

    with SceneSet(_scene_dir(scenes)) as scene_set:
        table = Table("log", "file", "source", "seed")
        for name in scene_set.logs():
            meta = read_metadata(scene_set.log_path(name))
            table.add_row(
                name, str(scene_set.log_path(name).relative_to(scene_set.root)), meta.source, str(meta.seed)
            )
        console = Console(markup=False)  # log names and sources are the files' strings
        console.print(table)
        for split in scene_set.splits():
            console.print(f"split {split}: {len(scene_set.tokens(split))} tokens")


@scenes_app.command("info")
def info_command(
    scenes: Path | None = typer.Argument(None, help="scene-set directory (default: bundled scenes)"),
) -> None:
    """Summarise a scene set: tokens per split, commands, objects, junctions, speeds."""
    from rich.console import Console
    from rich.table import Table

    from navsim_lite.io import SceneSet, read_log
    from navsim_lite.scenes.stats import log_statistics, summarise

    with SceneSet(_scene_dir(scenes)) as scene_set:
        root = scene_set.root
        splits = {split: scene_set.tokens(split) for split in scene_set.splits()} or {
            "all": scene_set.tokens()
        }
        paths = {name: scene_set.log_path(name) for name in scene_set.logs()}
    stats = {name: log_statistics(read_log(path)) for name, path in paths.items()}
    table = Table(
        "split",
        "logs",
        "tokens",
        "left / straight / right",
        "agent ahead or crossing",
        "objects / token",
        "ego speed (median)",
    )
    for split, tokens in splits.items():
        row = summarise(stats, tokens)
        table.add_row(
            split,
            str(row["logs"]),
            str(row["tokens"]),
            f"{row['left']:.0%} / {row['straight']:.0%} / {row['right']:.0%}",
            f"{row['interaction']:.0%}",
            f"{row['objects_per_token']:.1f}",
            f"{row['median_speed']:.1f} m/s",
        )
    console = Console(markup=False)  # split names are the index's strings
    console.print(f"scene set {root}")
    console.print(table)


@scenes_app.command("plot")
def plot_command(
    token: str = typer.Argument(..., help="scene token LOG.TICK"),
    out: Path = typer.Option(..., "--out", help="PNG to write"),
    scenes: Path | None = typer.Option(
        None, "--scenes", help="scene-set directory (default: bundled scenes)"
    ),
    radius: float = typer.Option(60.0, "--radius", help="metres shown around the ego"),
) -> None:
    """Bird's-eye picture of one scene: map, boxes, lights, ego history and human future."""
    from navsim_lite.io import SceneSet
    from navsim_lite.scenes.plot import plot_scene

    with SceneSet(_scene_dir(scenes)) as scene_set:
        scene = scene_set.scene(token)
    print(plot_scene(scene, out, radius_m=radius))


@scenes_app.command("freeze")
def freeze_command(
    scenes: Path = typer.Option(..., "--scenes", help="scene set the published results were made on"),
    split: str = typer.Option(..., "--split", help="train, val or test"),
    out: Path | None = typer.Option(
        None, "--out", help="manifest to write (default: the package's scenes/canonical/SPLIT.json)"
    ),
) -> None:
    """Release time: freeze a split of a scene set into the canonical split's manifest (log digests,
    tokens, fingerprint) that first uses check their generated logs against."""
    from navsim_lite.scenes.canonical import freeze_manifest, write_manifest

    manifest = freeze_manifest(scenes, split)
    path = write_manifest(manifest, out)
    count = len(manifest.tokens) if manifest.tokens is not None else "every"
    typer.echo(
        f"{split}: {len(manifest.logs)} logs, {count} tokens, fingerprint {manifest.fingerprint} -> {path}"
    )
