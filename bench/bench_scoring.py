"""Scorer throughput: scenes/s and proposals/s for P = 2, 256 and 8192 proposals per scene, one scene at a
time and batched over scenes, on the official parity cases (../shared/parity/cases).

Official NAVSIM v1.1 takes about 27 ms to simulate and score the 2 proposals (PDM-Closed + agent) of one
scene on these machines (issue 3); the ratios below are against that figure. Run:

    .venv/bin/python bench/bench_scoring.py [--repeats 3] [--batch 256]

Each line gives the wall time and the CPU time of this process (on a shared machine the CPU time is what
the work costs; wall time also counts waiting for a core). Vocabulary runs are shown with and without
per-proposal explanations (``explain=False`` is what training-target generation would use).
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path

import numpy as np

OFFICIAL_MS_PER_SCENE = 27.0
CASES = Path(__file__).resolve().parents[1] / ".." / "shared" / "parity" / "cases"


def _best(fn, repeats: int, setup=None) -> tuple[float, float]:
    """Best wall-clock and best CPU (process) time over ``repeats`` runs of ``fn(setup())`` (``setup`` is
    not timed). On a shared machine the CPU time is what the work costs; the wall time also counts
    waiting for a core."""
    best_wall = best_cpu = np.inf
    for _ in range(repeats):
        argument = setup() if setup else None
        wall, cpu = time.perf_counter(), time.process_time()
        fn(argument) if setup else fn()
        best_wall = min(best_wall, time.perf_counter() - wall)
        best_cpu = min(best_cpu, time.process_time() - cpu)
    return best_wall, best_cpu


def _report(label: str, scenes: int, proposals: int, timing: tuple[float, float]) -> None:
    """One line: scenes/s and proposals/s by wall and CPU time, and the proposals/s ratio to official
    NAVSIM's 2 proposals per 27 ms (for P = 2 that is the per-scene speed-up)."""
    wall, cpu = timing
    official = 2 / (OFFICIAL_MS_PER_SCENE * 1e-3)
    print(
        f"{label:34s} wall {scenes / wall:8.1f} scenes/s {proposals / wall:8.0f} proposals/s "
        f"(x{proposals / wall / official:6.1f}) | cpu {scenes / cpu:8.1f} scenes/s {proposals / cpu:8.0f} "
        f"proposals/s (x{proposals / cpu / official:6.1f})"
    )


def main() -> int:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--batch", type=int, default=256, help="scenes per batch for the batched run")
    args = parser.parse_args()
    if not CASES.is_dir():
        print(f"parity cases not found at {CASES}", file=sys.stderr)
        return 1
    from navsim_lite.scoring import ScoringScene, score_plans, score_scenes

    cases = [
        json.loads(p.read_text()) for p in sorted(CASES.glob("*.json")) if not p.name.endswith(".out.json")
    ]
    scenes = [ScoringScene.from_case(c, c.get("name", "case")) for c in cases]
    plans = [np.asarray(c["agent_trajectory"]["poses"], dtype=np.float64)[None] for c in cases]
    references = [np.asarray(c["pdm_closed_trajectory"]["poses"], dtype=np.float64) for c in cases]
    print(f"{len(scenes)} parity scenes, {os.cpu_count()} CPUs, numpy {np.__version__}")

    def one_at_a_time(scene_list=scenes):
        for scene, plan, reference in zip(scene_list, plans, references, strict=True):
            score_plans(scene, plan, 0.5, reference)

    print(
        f"(x...) = proposals/s over official NAVSIM's 2 proposals per {OFFICIAL_MS_PER_SCENE:.0f} ms (74/s)"
    )

    # Cold: freshly parsed scenes, so the per-scene packing (object corners, polygon bands, centreline
    # chunks) is part of the time, as when every scene is scored once. Warm: the packs are cached on the
    # scenes, as when a metric-cache scene is scored again (training targets, several agents).
    def fresh():
        return [ScoringScene.from_case(c, c.get("name", "case")) for c in cases]

    cold = _best(one_at_a_time, args.repeats, setup=fresh)
    _report("P=2 one scene at a time, cold", len(scenes), 2 * len(scenes), cold)
    one_at_a_time()  # warm caches (scene packs, savgol operators)
    single = _best(one_at_a_time, args.repeats)
    _report("P=2 one scene at a time", len(scenes), 2 * len(scenes), single)

    repeat = int(np.ceil(args.batch / len(scenes)))
    batch_scenes = (scenes * repeat)[: args.batch]
    batch_plans = (plans * repeat)[: args.batch]
    batch_refs = (references * repeat)[: args.batch]
    batched = _best(lambda: score_scenes(batch_scenes, batch_plans, batch_refs), args.repeats)
    _report(f"P=2 {len(batch_scenes)} scenes batched", len(batch_scenes), 2 * len(batch_scenes), batched)
    per_scene = [(t[0] / len(scenes), t[1] / len(scenes)) for t in (cold, single)]
    per_batched = (batched[0] / len(batch_scenes), batched[1] / len(batch_scenes))
    print(
        f"{'':34s} per scene: one at a time {per_scene[1][0] * 1e3:.3f} ms wall / {per_scene[1][1] * 1e3:.3f} ms "
        f"cpu (cold {per_scene[0][0] * 1e3:.3f} / {per_scene[0][1] * 1e3:.3f}), batched "
        f"{per_batched[0] * 1e3:.3f} / {per_batched[1] * 1e3:.3f} ms; batched is x{per_scene[1][0] / per_batched[0]:.1f} "
        f"wall, x{per_scene[1][1] / per_batched[1]:.1f} cpu faster per scene than one at a time"
    )

    rng = np.random.default_rng(0)
    scene, reference = scenes[0], references[0]
    for count in (256, 8192):
        # A vocabulary of plans: arcs at various speeds and curvatures.
        speed = rng.uniform(0.0, 15.0, count)[:, None]
        curvature = rng.uniform(-0.05, 0.05, count)[:, None]
        t = np.arange(1, 9)[None, :] * 0.5
        heading = curvature * speed * t
        vocabulary = np.stack(
            [speed * t * np.cos(heading / 2), speed * t * np.sin(heading / 2), heading], axis=-1
        )
        for explain in (True, False):
            timing = _best(
                lambda v=vocabulary, e=explain: score_plans(scene, v, 0.5, reference, explain=e), args.repeats
            )
            _report(f"P={count} one scene explain={explain}", 1, count, timing)
            print(f"{'':34s} {count} proposals in {timing[0]:.3f} s wall, {timing[1]:.3f} s cpu")
    return 0


if __name__ == "__main__":
    sys.exit(main())
