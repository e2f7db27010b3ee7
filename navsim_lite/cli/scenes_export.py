"""``navsim-lite scenes export-cases``: a run's scenes and plans as parity cases (../shared/parity format),
so that parity and speed can be checked on any scene with `score-cases` or the official scorer."""

from __future__ import annotations

from pathlib import Path

import typer

from navsim_lite.cli.app import scenes_app


@scenes_app.command("export-cases")
def export_cases(
    tokens: list[str] = typer.Argument(..., help="Scene tokens of the run to export."),
    plans: Path = typer.Option(
        ..., "--plans", help="Run folder of `navsim-lite eval` (its run.json and plans.npz)."
    ),
    out: Path = typer.Option(..., "--out", help="Folder for the cases, one TOKEN.json each."),
    scenes: Path | None = typer.Option(None, help="Scene folder (default: the run's, from its run.json)."),
    cache: Path | None = typer.Option(
        None, help="Metric cache folder, built on demand (default: $NAVSIM_LITE_CACHE/metric_cache)."
    ),
) -> None:
    """Write each token's metric-cache content (ego state, map crop, route, centreline, the 10 Hz
    observations, the PDM-Closed reference) and the run's plan as a `navsim-v1.1-pdms-case/1` case. The
    plans are at the agents' 0.5 s interval. `navsim-lite score-cases OUT` then scores them as eval did;
    the official scorer reads them too. The format implies NAVSIM's Pacifica as the ego box: scenes scored
    with another box (the CommonRoad and ScenarioNet imports score the recorded car) are exported with a
    warning, and their case scores are the Pacifica's."""
    import json

    from rich.console import Console

    from navsim_lite.agent import INTERVAL_S
    from navsim_lite.cache.metric_cache import REFERENCE_INTERVAL_S, MetricCache
    from navsim_lite.errors import InputError
    from navsim_lite.evaluation.results import PLANS_FILE, atomic_write_text, read_plans
    from navsim_lite.evaluation.scoring import default_cache_dir, scoring_profile
    from navsim_lite.io import SceneSet
    from navsim_lite.scene.vehicle import PACIFICA
    from navsim_lite.scoring import case_from_scene

    run_file = plans / "run.json"
    if not run_file.is_file():
        raise InputError(f"{run_file}: no run.json: --plans must be a run folder of `navsim-lite eval`")
    run = json.loads(run_file.read_text())
    profile_name = run.get("scorer", {}).get("profile", "navsim-v1.1")
    profile = scoring_profile(profile_name)
    if profile.version != "v1":
        raise InputError(
            f"{run_file}: scorer.profile {profile_name!r} scores EPDMS; the case format is PDMS v1.1"
        )
    planned = read_plans(plans / PLANS_FILE)
    missing = [token for token in tokens if token not in planned]
    if missing:
        raise InputError(f"{plans / PLANS_FILE}: no plan for token {missing[0]!r} ({len(missing)} missing)")
    scene_dir = scenes or Path(run.get("source", {}).get("scenes", ""))
    metric_cache = MetricCache(cache or default_cache_dir(), SceneSet(scene_dir), profile.simulation)
    console = Console(stderr=True, markup=False)
    out.mkdir(parents=True, exist_ok=True)
    for token in tokens:
        entry = metric_cache.get(token)
        scene = entry.scoring_scene
        description = f"navsim-lite scene {token} of {scene_dir}, plan of {plans} ({run.get('agent', '?')})"
        if scene.vehicle != PACIFICA:
            note = (
                f"eval scored the recorded car's box ({scene.vehicle.length:.3f} x {scene.vehicle.width:.3f} m); "
                "the case format implies the Pacifica, so case scores are the Pacifica's"
            )
            console.print(f"warning: {token}: {note}")
            description += f"; {note}"
        case = case_from_scene(
            scene, planned[token], INTERVAL_S, entry.reference_poses, REFERENCE_INTERVAL_S, description
        )
        atomic_write_text(out / f"{token}.json", json.dumps(case))
    console.print(f"{len(tokens)} case(s) in {out}; score them with: navsim-lite score-cases {out}")
