"""``navsim-lite cache build`` and ``navsim-lite scenes filter``."""

from __future__ import annotations

from pathlib import Path

import typer

from navsim_lite.cli.app import BUILT_IN_SCENES, cache_app, scenes_app

UNFILTERED_SUFFIX = "_unfiltered"


def _scene_dir(scenes: Path | None, split: str) -> Path:
    if scenes is not None:
        return scenes
    from navsim_lite.evaluation.sources import built_in_scene_dir

    return built_in_scene_dir(split)


def _default_cache_dir() -> Path:
    """The evaluation runner's cache (``$NAVSIM_LITE_CACHE/metric_cache``): build once, evaluate from it."""
    from navsim_lite.evaluation.scoring import default_cache_dir

    return default_cache_dir()


def _progress():
    from navsim_lite.progress import counting_progress

    return counting_progress(remaining=False)


@cache_app.command("build")
def build(
    split: str = typer.Option("test", help="Split of the scene set whose tokens to cache."),
    scenes: Path | None = typer.Option(None, help=f"Scene set directory ({BUILT_IN_SCENES})."),
    out: Path | None = typer.Option(None, help="Cache directory (default: $NAVSIM_LITE_CACHE/metric_cache)."),
    workers: int = typer.Option(1, min=1, help="Processes; work is split by log."),
    profile: str = typer.Option("navsim-v1.1", help="Scorer profile: navsim-v1.1 or corrected."),
) -> None:
    """Build the metric cache (PDM-Closed reference, objects, map crop, route) of a split. Resumes:
    entries that are current for their scene and the scorer are kept."""
    from navsim_lite.cache.metric_cache import build_cache
    from navsim_lite.errors import InputError
    from navsim_lite.io import SceneSet

    scene_dir = _scene_dir(scenes, split)
    scene_set = SceneSet(scene_dir)
    if split not in scene_set.splits():
        raise InputError(
            f"{scene_dir}: no split {split!r} (splits: {', '.join(scene_set.splits()) or 'none'})"
        )
    tokens = scene_set.tokens(split)
    cache_dir = out or _default_cache_dir()
    with _progress() as progress:
        task = progress.add_task(f"metric cache {split}", total=len(tokens))
        report = build_cache(
            cache_dir,
            scene_dir,
            tokens,
            profile=profile,
            workers=workers,
            on_log_done=lambda n: progress.advance(task, n),
        )
    typer.echo(
        f"{cache_dir}: {report.built} built, {report.reused} already current, {len(report.failed)} failed"
    )
    for token, problem in sorted(report.failed.items())[:20]:
        typer.echo(f"  {token}: {problem}", err=True)
    if report.failed:
        raise typer.Exit(1)


@scenes_app.command("filter")
def filter_split(
    scenes: Path | None = typer.Option(None, help=f"Scene set directory ({BUILT_IN_SCENES})."),
    split: str = typer.Option("test", help="Split to filter."),
    out_split: str | None = typer.Option(None, help="Name of the filtered split (default: SPLIT itself)."),
    cache: Path | None = typer.Option(
        None, help="Metric cache directory (default: $NAVSIM_LITE_CACHE/metric_cache)."
    ),
    human_threshold: float = typer.Option(0.8, help="Drop tokens whose human log scores PDMS below this."),
    cv_threshold: float = typer.Option(
        0.8, help="Drop tokens a constant-velocity plan scores at least this."
    ),
    profile: str = typer.Option("navsim-v1.1"),
    workers: int = typer.Option(1, min=1, help="Processes; work is split by log."),
) -> None:
    """navtest-like filter: drop tokens the human log fails and tokens a constant-velocity plan solves.

    The unfiltered tokens are kept as split SPLIT_unfiltered (and re-read from there when the command
    runs again); the filtered tokens become OUT_SPLIT (SPLIT by default, so ``--split test`` means the
    filtered split from then on). A per-token report goes to SCENES/filters/OUT_SPLIT.json.
    """
    import json

    from navsim_lite.errors import InputError
    from navsim_lite.io import SceneSet
    from navsim_lite.scenes.filters import filter_verdicts

    scene_dir = _scene_dir(scenes, split)
    scene_set = SceneSet(scene_dir)
    source_split = split + UNFILTERED_SUFFIX if split + UNFILTERED_SUFFIX in scene_set.splits() else split
    if source_split not in scene_set.splits():
        raise InputError(
            f"{scene_dir}: no split {split!r} (splits: {', '.join(scene_set.splits()) or 'none'})"
        )
    tokens = scene_set.tokens(source_split)
    cache_dir = cache or _default_cache_dir()
    from navsim_lite.cache.metric_cache import group_by_log

    groups = group_by_log(tokens)
    jobs = [
        (str(scene_dir), str(cache_dir), profile, human_threshold, cv_threshold, group)
        for group in groups.values()
    ]
    by_token = {}
    with _progress() as progress:
        task = progress.add_task(f"filter {source_split}", total=len(tokens))
        for verdicts in _map(_judge_log, jobs, workers):
            by_token.update({v.token: v for v in verdicts})
            progress.advance(task, len(verdicts))
    verdicts = [by_token[t] for t in tokens]  # split order, whatever order the logs finished in
    report = filter_verdicts(verdicts)
    target = out_split or split
    scene_set.set_split(split + UNFILTERED_SUFFIX, tokens)
    scene_set.set_split(target, report.kept)
    scene_set.write_index()
    report_path = scene_dir / "filters" / f"{target}.json"
    report_path.parent.mkdir(parents=True, exist_ok=True)
    payload = {
        "source_split": source_split,
        "thresholds": {"human": human_threshold, "constant_velocity": cv_threshold},
        **report.to_json(),
    }
    tmp = report_path.with_suffix(".json.tmp")
    tmp.write_text(json.dumps(payload, indent=1))
    tmp.replace(report_path)
    typer.echo(
        f"{source_split}: {len(tokens)} tokens; removed {report.removed['human']} (human PDMS < {human_threshold}), "
        f"{report.removed['constant_velocity']} (constant velocity PDMS >= {cv_threshold}); "
        f"kept {len(report.kept)} as split {target!r}; unfiltered kept as {split + UNFILTERED_SUFFIX!r}"
    )


def _map(function, jobs, workers: int):
    """``function`` over ``jobs``, in worker processes when ``workers`` > 1; results as they finish."""
    if workers <= 1:
        yield from map(function, jobs)
        return
    from concurrent.futures import ProcessPoolExecutor, as_completed

    with ProcessPoolExecutor(max_workers=workers) as pool:
        for future in as_completed([pool.submit(function, job) for job in jobs]):
            yield future.result()


def _judge_log(job):
    """Worker: the filter verdicts of one log's tokens, each token's plans scored against its cache entry."""
    from navsim_lite.cache.metric_cache import MetricCache
    from navsim_lite.io import SceneSet
    from navsim_lite.scenes.filters import judge_token

    scene_dir, cache_dir, profile, human_threshold, cv_threshold, tokens = job
    scene_set = SceneSet(scene_dir)
    metric_cache = MetricCache(cache_dir, scene_set, profile)
    verdicts = []
    for token in tokens:
        scene = scene_set.scene(token)
        entry = metric_cache.get_scene(scene)
        verdicts.append(
            judge_token(
                scene,
                lambda _, plan, interval_s, entry=entry: float(entry.score(plan, interval_s).score[0]),
                human_threshold,
                cv_threshold,
            )
        )
    return verdicts
