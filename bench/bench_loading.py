"""Scene loading speed: one token's scene through the chunk index (read_scene) against the whole log
(read_log), on a log of realistic size (200 ticks at 10 Hz, 60 tracks, ~300 lanes and connectors).

    .venv/bin/python bench/bench_loading.py [--repeats 5]

Prints file size, write time, and medians over the repeats; the ratios compare numbers from this run only.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import tempfile
import time
from pathlib import Path

REPO_ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO_ROOT))

from navsim_lite.io import SceneSet, read_agent_input, read_log, read_scene, write_log  # noqa: E402
from tests.fixtures.roads import junction_road_log  # noqa: E402


def _median_seconds(action, repeats: int) -> tuple[float, float]:
    """Median wall and CPU seconds of ``action`` (CPU time is steadier on a shared machine)."""
    wall, cpu = [], []
    for _ in range(repeats):
        start_wall, start_cpu = time.perf_counter(), time.process_time()
        action()
        wall.append(time.perf_counter() - start_wall)
        cpu.append(time.process_time() - start_cpu)
    return statistics.median(wall), statistics.median(cpu)


def _per(seconds: tuple[float, float], count: int) -> tuple[float, float]:
    return seconds[0] / count, seconds[1] / count


def _row(label: str, seconds: tuple[float, float], unit: str) -> None:
    wall, cpu = seconds
    print(
        f"{label:<40} wall {wall * 1e3:7.2f} ms ({1 / wall:6.1f} {unit}/s)   cpu {cpu * 1e3:7.2f} ms ({1 / cpu:6.1f} {unit}/s)"
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=5)
    args = parser.parse_args()

    log = junction_road_log("bench-000001", num_ticks=200, num_tracks=60, num_segments=75, point_spacing=2.0)
    tokens = log.tokens()
    print(
        f"log: {log.num_ticks} ticks, {log.tracks.num_objects} tracks, {len(log.map.lanes)} lanes+connectors, "
        f"{len(log.map.roadblocks)} roadblocks, {len(log.map.areas)} areas, {len(tokens)} tokens"
    )
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / f"{log.name}.mcap"
        write_s = _median_seconds(lambda: write_log(log, path), args.repeats)
        print(f"file size {path.stat().st_size / 1024:.0f} KiB")
        read_log_s = _median_seconds(lambda: read_log(path), args.repeats)

        def every_scene_cold():
            for token in tokens:
                read_scene(path, token)

        def every_scene_from_read_log():
            whole = read_log(path)
            for token in tokens:
                whole.scene(token)

        def every_agent_input():
            for token in tokens:
                read_agent_input(path, token)

        scene_set = SceneSet(Path(tmp))
        scene_set.scene(tokens[0])  # opens the log and decodes its map once

        def every_scene_warm():
            for token in tokens:
                scene_set.scene(token)

        cold_s = _per(_median_seconds(every_scene_cold, args.repeats), len(tokens))
        warm_s = _per(_median_seconds(every_scene_warm, args.repeats), len(tokens))
        via_log_s = _per(_median_seconds(every_scene_from_read_log, args.repeats), len(tokens))
        agent_input_s = _per(_median_seconds(every_agent_input, args.repeats), len(tokens))
        scene_set.close()

    _row("write_log", write_s, "logs")
    _row("read_log", read_log_s, "logs")
    _row("read_scene (opens the file each call)", cold_s, "scenes")
    _row("SceneSet.scene (log open, map decoded)", warm_s, "scenes")
    _row("read_agent_input", agent_input_s, "inputs")
    _row("read_log + Log.scene over all tokens", via_log_s, "scenes")
    for label, seconds in (
        ("read_scene", cold_s),
        ("SceneSet.scene", warm_s),
        ("read_agent_input", agent_input_s),
    ):
        print(
            f"ratio read_log time / {label} time: wall {read_log_s[0] / seconds[0]:.2f}, cpu {read_log_s[1] / seconds[1]:.2f}"
        )


if __name__ == "__main__":
    main()
