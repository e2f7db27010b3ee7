"""``navsim-lite viz``: a rerun recording of one token with every run's plan, simulated ego and scores."""

from __future__ import annotations

from pathlib import Path

import typer

from navsim_lite.cli.app import app


@app.command("viz")
def viz_command(
    token: str = typer.Argument(..., help="scene token to record"),
    run_dirs: list[Path] = typer.Option(
        ..., "--runs", help="run folder written by navsim-lite eval (repeat for several runs)"
    ),
    out: Path = typer.Option(None, "--out", help="recording to write (default: TOKEN.rrd)"),
    scenes: Path = typer.Option(
        None, "--scenes", help="scene folder of the runs (default: from summary.json)"
    ),
    cache: Path = typer.Option(
        None,
        "--cache",
        help="metric cache that re-simulates and re-scores the plans (default: $NAVSIM_LITE_CACHE/metric_cache)",
    ),
    sensors: bool = typer.Option(
        True, "--sensors/--no-sensors", help="record the camera and LiDAR of the token's four history frames"
    ),
) -> None:
    """Record a token over time (map, objects, traffic lights, ego, camera, LiDAR) with each run's plan, its
    simulated ego states and per-step scores, into a .rrd file; open it with ``rerun FILE.rrd``."""
    import time

    from navsim_lite.cache.metric_cache import MetricCache
    from navsim_lite.cli.evaluate import _run_scene_source
    from navsim_lite.errors import InputError
    from navsim_lite.evaluation.scoring import default_cache_dir
    from navsim_lite.leaderboard import load_runs
    from navsim_lite.leaderboard.recording import record_token, trace_run
    from navsim_lite.leaderboard.report import run_labels

    started = time.perf_counter()
    runs = load_runs(run_dirs)
    source = _run_scene_source(runs[0], scenes)
    scene = source.scene(token)
    caches: dict[str, MetricCache] = {}
    traces = []
    for run, label in zip(runs, run_labels(runs), strict=True):
        plan = run.plans.get(token)
        if plan is None:
            row = run.row(token)
            why = f"the agent failed on it: {row.get('error')}" if row else "its scores.csv has no such token"
            raise InputError(f"{run.path}: no plan for token {token!r} ({why})")
        profile = run.summary.get("scorer", {}).get("profile", "navsim-v1.1")
        if profile not in caches:
            caches[profile] = MetricCache(cache or default_cache_dir(), source, profile)
        interval_s = float(run.summary.get("agent_config", {}).get("interval_s", 0.5))
        traces.append(trace_run(label, plan, interval_s, caches[profile].get_scene(scene), run.row(token)))
    frames = _sensor_frames(scene) if sensors else []
    path = out if out is not None else Path(f"{token}.rrd")
    record_token(scene, traces, path, frames)
    for trace in traces:
        if trace.note:
            typer.echo(f"note: {trace.label}: {trace.note}", err=True)
    typer.echo(
        f"token {token}: {len(traces)} runs, {len(frames)} sensor frames -> {path} "
        f"({path.stat().st_size / 1e6:.1f} MB, {time.perf_counter() - started:.1f} s)"
    )


def _sensor_frames(scene):
    """Camera and LiDAR of the token's history frames, as the agent would load them (stored in the log or
    rendered from its geometry)."""
    from navsim_lite.sensors import load_sensors

    return load_sensors(scene.agent_input(), camera=True, lidar=True)
