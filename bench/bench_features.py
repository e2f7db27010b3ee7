"""Feature cache speed: how fast each shared perception builder computes (tokens/s), how fast a cold
cache builds, and how fast a warm cache loads (samples/s, every key of every builder).

    .venv/bin/python bench/bench_features.py                       # the bundled mini scenes
    .venv/bin/python bench/bench_features.py --scenes DIR --split train --logs 8 --workers 2

The camera builder's time includes rendering the frame that the LiDAR builder then reads (one ray cast
serves both sensors), so the LiDAR figure is its histogram alone.
"""

from __future__ import annotations

import argparse
import tempfile
import time
from collections import defaultdict
from pathlib import Path


def main() -> None:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument(
        "--scenes", type=Path, default=None, help="scene folder (default: the bundled scenes)"
    )
    parser.add_argument("--split", default=None, help="split (default: test, or the bundled scenes' own)")
    parser.add_argument("--logs", type=int, default=None, help="use only the first N logs of the split")
    parser.add_argument("--workers", type=int, default=1, help="processes for the cold cache build")
    parser.add_argument("--loads", type=int, default=3, help="warm loads to time (the best counts)")
    args = parser.parse_args()

    from navsim_lite.agent import FeatureBuilder
    from navsim_lite.evaluation.sources import SceneDirSource
    from navsim_lite.scene import parse_token
    from navsim_lite.training.feature_cache import FeatureCache, shared_builders

    source = SceneDirSource(args.scenes, args.split)
    tokens = source.tokens()
    if args.logs is not None:
        logs = sorted({parse_token(t)[0] for t in tokens})[: args.logs]
        tokens = [t for t in tokens if parse_token(t)[0] in logs]
    builders = shared_builders()
    print(f"{source.describe()['scenes']} split {source.resolved_split()}: {len(tokens)} tokens")

    # Builders one by one, in the order the cache runs them, each token read once.
    seconds: dict[str, float] = defaultdict(float)
    read_s = 0.0
    for token in tokens:
        started = time.perf_counter()
        agent_input, scene = source.agent_input(token), source.scene(token)
        read_s += time.perf_counter() - started
        for builder in builders:
            started = time.perf_counter()
            if isinstance(builder, FeatureBuilder):
                builder.compute_features(agent_input)
            else:
                builder.compute_targets(scene)
            seconds[builder.name] += time.perf_counter() - started
    print(f"  reading the agent input and scene: {len(tokens) / read_s:8.1f} tokens/s")
    for builder in builders:
        print(f"  {builder.name:<20} {len(tokens) / seconds[builder.name]:8.1f} tokens/s")
    total = read_s + sum(seconds.values())
    print(
        f"  all builders, one process: {len(tokens) / total:.1f} tokens/s ({total / len(tokens) * 1e3:.0f} ms/token)"
    )

    with tempfile.TemporaryDirectory() as root:
        cache = FeatureCache(root)
        report = cache.build(builders, source, tokens, workers=args.workers)
        print(
            f"cold build, {args.workers} worker(s): {report.built} tokens in {report.seconds:.1f} s = "
            f"{report.built / report.seconds:.1f} tokens/s; {report.bytes / 1e6:.1f} MB "
            f"({report.bytes / len(tokens) / 1e3:.1f} KB/token)"
        )
        best = float("inf")
        for _ in range(args.loads):
            started = time.perf_counter()
            arrays = FeatureCache(root).load(builders, source, tokens)
            best = min(best, time.perf_counter() - started)
        in_ram = sum(a.nbytes for a in arrays.values())
        print(
            f"warm load: {len(tokens)} samples in {best:.3f} s = {len(tokens) / best:.0f} samples/s "
            f"({in_ram / len(tokens) / 1e3:.1f} KB/sample in RAM)"
        )


if __name__ == "__main__":
    main()
