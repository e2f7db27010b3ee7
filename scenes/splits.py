"""Synthetic splits: which seeds make which logs, and generating a split into a scene set.

Every log's seed is ``split base + 100_000 * seed + index``: the splits never share a seed, and a log
depends on its seed only, so any number of workers writes the same files. A run that is stopped
resumes: logs already on disk are kept.
"""

from __future__ import annotations

import multiprocessing
import os
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

from navsim_lite.errors import InputError
from navsim_lite.scene.log import FRAME_STRIDE, FUTURE_TICKS, HISTORY_TICKS

LOGS_PER_SEED = 100_000


@dataclass(frozen=True)
class SplitSpec:
    name: str
    seed_base: int
    default_logs: int


# 200-tick logs hold 27 tokens: train 400 logs = 10,800 tokens (the learned agents' data), val 45 = 1,215,
# test 160 = 4,320. The navtest-like filter (``navsim-lite scenes filter``) keeps about 30% of tokens
# (measured on the 160 test logs, generator version 2: 1,284 of 4,320 kept), so the filtered test split
# holds >= 1,000 tokens and the filtered val split >= 300.
SPLITS = {
    "mini": SplitSpec("mini", 4_000_000_000, 4),
    "train": SplitSpec("train", 1_000_000_000, 400),
    "val": SplitSpec("val", 2_000_000_000, 45),
    "test": SplitSpec("test", 3_000_000_000, 160),
}


def split_spec(split: str) -> SplitSpec:
    if split not in SPLITS:
        raise InputError(f"unknown split {split!r}: choose one of {', '.join(SPLITS)}")
    return SPLITS[split]


def log_seed(split: str, index: int, seed: int = 0) -> int:
    if not 0 <= index < LOGS_PER_SEED:
        raise InputError(
            f"log index {index} out of range: a split holds at most {LOGS_PER_SEED} logs per seed"
        )
    if seed < 0:
        raise InputError(f"--seed must be >= 0, got {seed}")
    return split_spec(split).seed_base + LOGS_PER_SEED * seed + index


def log_name(split: str, index: int, seed: int = 0) -> str:
    return f"town-{split}-{seed}-{index:05d}"


def tokens_per_log(num_ticks: int) -> int:
    return len(range(HISTORY_TICKS, num_ticks - FUTURE_TICKS, FRAME_STRIDE))


@dataclass(frozen=True)
class LogResult:
    name: str
    relpath: str
    generated: bool  # False: it was already on disk
    error: str | None = None


def _generate_one(job: tuple[str, int, str, str, int, bool]) -> LogResult:
    from navsim_lite.io import write_log
    from navsim_lite.scenes.synthetic.generator import GenerationError, generate_log
    from navsim_lite.sensors import write_log_with_sensors

    name, seed, out, relpath, num_ticks, sensors = job
    path = Path(out) / relpath
    if path.is_file() and _readable(path, name):
        return LogResult(name, relpath, generated=False)
    try:
        log = generate_log(name, seed, num_ticks=num_ticks)
    except GenerationError as error:
        return LogResult(name, relpath, generated=True, error=str(error))
    (write_log_with_sensors if sensors else write_log)(log, path)
    return LogResult(name, relpath, generated=True)


def _readable(path: Path, name: str) -> bool:
    from navsim_lite.errors import SceneLogError
    from navsim_lite.io import LogFile

    try:
        with LogFile(path) as log_file:
            return log_file.log_name == name
    except SceneLogError:
        return False


def generate_split(
    split: str,
    out: str | os.PathLike,
    num_logs: int | None = None,
    seed: int = 0,
    workers: int = 1,
    num_ticks: int | None = None,
    on_log_done: Callable[[LogResult], None] | None = None,
    sensors: bool = False,
) -> list[LogResult]:
    """Generate ``num_logs`` logs of ``split`` into ``out/<split>/`` and record them and the split's tokens
    in ``out/index.json`` (other splits already there are kept). With ``sensors``, every frame's camera
    image and LiDAR sweep are rendered into the logs' sensor channels."""
    from navsim_lite.io import SceneSet, read_tokens
    from navsim_lite.scenes.synthetic.generator import LOG_TICKS

    spec = split_spec(split)
    num_logs = spec.default_logs if num_logs is None else num_logs
    if num_logs < 1:
        raise InputError(f"--logs must be at least 1, got {num_logs}")
    if workers < 1:
        raise InputError(f"--workers must be at least 1, got {workers}")
    num_ticks = LOG_TICKS if num_ticks is None else num_ticks
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    jobs = [
        (
            log_name(split, i, seed),
            log_seed(split, i, seed),
            str(out),
            f"{split}/{log_name(split, i, seed)}.mcap",
            num_ticks,
            sensors,
        )
        for i in range(num_logs)
    ]
    results = []
    if workers == 1:
        for job in jobs:
            results.append(_generate_one(job))
            if on_log_done:
                on_log_done(results[-1])
    else:
        # libsumo runs one simulation per process; spawn keeps workers free of the parent's state
        with multiprocessing.get_context("spawn").Pool(min(workers, len(jobs))) as pool:
            for result in pool.imap(_generate_one, jobs):
                results.append(result)
                if on_log_done:
                    on_log_done(result)
    scene_set = SceneSet(out) if (out / "index.json").is_file() else SceneSet.create(out)
    tokens = []
    for result in results:
        if result.error is None:
            scene_set.add_log(result.name, result.relpath)
            tokens.extend(read_tokens(out / result.relpath))
    scene_set.set_split(split, tokens)
    scene_set.write_index()
    scene_set.close()
    return results


def generate_split_with_progress(
    split: str,
    out: str | os.PathLike,
    num_logs: int | None = None,
    seed: int = 0,
    workers: int = 1,
    sensors: bool = False,
    console=None,
) -> tuple[list[LogResult], float]:
    """`generate_split` behind a progress bar (one step per log) on ``console`` (rich's default: stdout);
    returns the results and the seconds it took."""
    import time

    from navsim_lite.progress import counting_progress

    total = split_spec(split).default_logs if num_logs is None else num_logs
    start = time.perf_counter()
    with counting_progress(console=console) as progress:
        task = progress.add_task(f"generating {split}", total=total)

        def done(result: LogResult) -> None:
            state = "failed" if result.error else ("generated" if result.generated else "kept")
            progress.update(task, advance=1, description=f"{state} {result.name}")

        results = generate_split(
            split, out, num_logs=num_logs, seed=seed, workers=workers, on_log_done=done, sensors=sensors
        )
    return results, time.perf_counter() - start
