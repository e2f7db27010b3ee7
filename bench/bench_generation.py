"""Synthetic log generation speed (logs/s) and the token figures the generator promises (turn
commands, agents ahead or crossing), measured on one test-like set.

    .venv/bin/python bench/bench_generation.py --logs 12 --workers 2

CPU seconds per log count this process, the workers and SUMO's netconvert (reaped children): on a loaded
machine they hold where logs/s does not.
"""

from __future__ import annotations

import argparse
import resource
import tempfile
import time
from collections import Counter
from pathlib import Path


def _cpu_seconds() -> float:
    own, children = resource.getrusage(resource.RUSAGE_SELF), resource.getrusage(resource.RUSAGE_CHILDREN)
    return own.ru_utime + own.ru_stime + children.ru_utime + children.ru_stime


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--logs", type=int, default=8)
    parser.add_argument("--workers", type=int, default=1)
    parser.add_argument("--split", default="test")
    parser.add_argument("--seed", type=int, default=7)
    args = parser.parse_args()

    from navsim_lite.io import SceneSet, read_log
    from navsim_lite.scenes.splits import generate_split
    from navsim_lite.scenes.stats import log_statistics, summarise
    from navsim_lite.scenes.synthetic.generator import count_types

    with tempfile.TemporaryDirectory() as out:
        start, cpu = time.perf_counter(), _cpu_seconds()
        results = generate_split(args.split, out, num_logs=args.logs, seed=args.seed, workers=args.workers)
        seconds, cpu = time.perf_counter() - start, _cpu_seconds() - cpu
        ok = [r for r in results if r.error is None]
        with SceneSet(out) as scene_set:
            tokens = scene_set.tokens(args.split)
        logs = [read_log(Path(out) / r.relpath) for r in ok]
        stats = {log.name: log_statistics(log) for log in logs}
        start = time.perf_counter()
        with SceneSet(out) as scene_set:
            for token in tokens:
                scene_set.scene(token)
        load_seconds = time.perf_counter() - start
    row = summarise(stats, tokens)
    types = Counter()
    for log in logs:
        types.update(count_types(log))
    junctions = Counter(kind for log in logs for kind in log.metadata.extra["junctions"])
    attempts = Counter(log.metadata.extra["attempt"] for log in logs)
    print(
        f"generated {len(ok)}/{len(results)} logs with {args.workers} worker(s) in {seconds:.1f} s: "
        f"{len(ok) / seconds:.3f} logs/s, {cpu / len(results):.2f} CPU s per log"
    )
    print(f"loaded {len(tokens)} scenes in {load_seconds:.2f} s: {len(tokens) / load_seconds:.1f} scenes/s")
    print(
        f"{row['tokens']} tokens: left {row['left']:.1%}, right {row['right']:.1%}, left or right "
        f"{row['left'] + row['right']:.1%}; agent within 20 m ahead or crossing {row['interaction']:.1%}; "
        f"{row['objects_per_token']:.1f} objects per token; median ego speed {row['median_speed']:.1f} m/s"
    )
    print(
        "tracks per log:",
        ", ".join(f"{name} {count / len(logs):.1f}" for name, count in sorted(types.items())),
    )
    print(
        "junctions per town:",
        ", ".join(f"{name} {count / len(logs):.1f}" for name, count in sorted(junctions.items())),
    )
    print("accepted at attempt:", dict(sorted(attempts.items())))


if __name__ == "__main__":
    main()
