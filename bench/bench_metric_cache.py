"""Metric-cache build time per token: the parts of an entry (PDM-Closed reference, objects and map crop)
in one process, then `build_cache` end to end (log reading and writing included) with 1 and 2 workers.

    .venv/bin/python bench/bench_metric_cache.py --scenes /work/data/synth --split test --tokens 200
    .venv/bin/python bench/bench_metric_cache.py ... --digests before.json   # write each entry's digest
    .venv/bin/python bench/bench_metric_cache.py ... --check before.json     # compare with them, exactly

Tokens are the first ``--tokens`` of the split in split order (whole logs, as `cache build` groups them).
CPU seconds are `time.process_time` (this process) or the reaped workers' user + system time, so they hold
on a loaded machine where wall time does not. A digest covers every array and value an entry stores
(as `save_record` writes it, without the key, which names the code version): the same digest is the same
entry bit for bit.
"""

from __future__ import annotations

import argparse
import hashlib
import json
import os
import resource
import tempfile
import time
from pathlib import Path

import numpy as np


def entry_digest(entry, scratch: Path) -> str:
    """Digest of every array an entry's file holds (name, dtype, shape, bytes; the JSON layout is one of
    them), not of the file's bytes: the compression level does not change it."""
    from navsim_lite.cache.store import save_record

    save_record(scratch, {"scoring_scene": entry.scoring_scene, "reference_poses": entry.reference_poses}, {})
    digest = hashlib.blake2b(digest_size=16)
    with np.load(scratch, allow_pickle=False) as arrays:
        for name in sorted(arrays.files):
            array = arrays[name]
            digest.update(f"{name} {array.dtype} {array.shape}".encode())
            digest.update(np.ascontiguousarray(array).tobytes())
    return digest.hexdigest()


def _children_cpu() -> float:
    usage = resource.getrusage(resource.RUSAGE_CHILDREN)
    return usage.ru_utime + usage.ru_stime


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--scenes", required=True, help="scene set directory")
    parser.add_argument("--split", default="test")
    parser.add_argument("--tokens", type=int, default=200)
    parser.add_argument(
        "--workers", type=int, nargs="*", default=[1, 2], help="worker counts for build_cache (none: skip)"
    )
    parser.add_argument("--digests", type=Path, help="write {token: entry digest} to this JSON file")
    parser.add_argument("--check", type=Path, help="compare the entries with digests written by --digests")
    parser.add_argument("--profile-out", type=Path, help="write a cProfile of the in-process builds here")
    args = parser.parse_args()

    import navsim_lite.planning.pdm_closed as pdm_closed
    from navsim_lite.cache.metric_cache import build_cache, build_entry, group_by_log
    from navsim_lite.io import SceneSet

    scene_set = SceneSet(args.scenes)
    tokens = scene_set.tokens(args.split)[: args.tokens]
    scenes = [scene_set.scene(token) for token in tokens]

    # The reference's share: build_entry looks plan_scene up when called, so a timing wrapper sees it.
    reference_cpu = 0.0
    plan_scene = pdm_closed.plan_scene

    def timed_plan_scene(*args, **kwargs):
        nonlocal reference_cpu
        start = time.process_time()
        try:
            return plan_scene(*args, **kwargs)
        finally:
            reference_cpu += time.process_time() - start

    pdm_closed.plan_scene = timed_plan_scene
    build_entry(scenes[0])  # numba's compiled kernels load from their cache once per process: not counted
    reference_cpu = 0.0
    profiler = None
    if args.profile_out:
        import cProfile

        profiler = cProfile.Profile()
        profiler.enable()
    entry_cpu = 0.0
    digests: dict[str, str] = {}
    with tempfile.TemporaryDirectory() as scratch_dir:
        scratch = Path(scratch_dir) / "entry.npz"
        for scene in scenes:
            start = time.process_time()
            entry = build_entry(scene)
            entry_cpu += time.process_time() - start
            digests[scene.token] = entry_digest(entry, scratch)
    pdm_closed.plan_scene = plan_scene
    if profiler is not None:
        profiler.disable()
        profiler.dump_stats(args.profile_out)
    objects_cpu = entry_cpu - reference_cpu
    n = len(scenes)
    print(f"{args.scenes} {args.split}: {n} tokens of {len(group_by_log(tokens))} logs")
    print(
        f"in process, CPU per token: PDM-Closed reference {1e3 * reference_cpu / n:.1f} ms, "
        f"objects + map crop + route {1e3 * objects_cpu / n:.1f} ms, "
        f"together {1e3 * (reference_cpu + objects_cpu) / n:.1f} ms"
    )
    if args.digests:
        args.digests.write_text(json.dumps(digests, indent=1, sort_keys=True))
        print(f"wrote {len(digests)} entry digests to {args.digests}")
    if args.check:
        expected = json.loads(args.check.read_text())
        common = sorted(set(expected) & set(digests))
        differ = [token for token in common if expected[token] != digests[token]]
        print(f"check against {args.check}: {len(common) - len(differ)}/{len(common)} entries identical")
        for token in differ[:10]:
            print(f"  differs: {token}")

    for workers in args.workers:
        with tempfile.TemporaryDirectory() as out:
            wall, cpu, children = time.perf_counter(), time.process_time(), _children_cpu()
            report = build_cache(out, args.scenes, tokens, workers=workers)
            wall = time.perf_counter() - wall
            cpu = time.process_time() - cpu + _children_cpu() - children
        assert report.built == n and not report.failed, report
        print(
            f"build_cache, {workers} worker(s): {n / wall:.1f} tokens/s, wall {1e3 * wall / n:.1f} ms per token, "
            f"CPU {1e3 * cpu / n:.1f} ms per token (load {os.getloadavg()[0]:.1f})"
        )


if __name__ == "__main__":
    main()
