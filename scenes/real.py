"""Import recorded traffic into a `SceneSet`, and build the real test splits from ../shared/data:
``real-ngsim`` (CommonRoad NGSIM Lankershim and Peachtree) and ``real-nuscenes`` (ScenarioNet
nuScenes-mini).

Each source file is converted in a worker process; its logs go to ``OUT/<split>/<log>.mcap`` and a
small record of what it produced to ``OUT/.imported/<split>/<file>.json``, written last, so an
interrupted run resumes from the files it had finished. The index lists the surviving tokens of every
split in sorted order, whatever the worker count.
"""

from __future__ import annotations

import json
import os
import time
from collections import Counter
from collections.abc import Callable, Sequence
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path

from navsim_lite.errors import InputError
from navsim_lite.scenes.importers.convert import safe_log_name

REPO_ROOT = Path(__file__).resolve().parents[1]
REAL_SPLITS = {
    "real-ngsim": ("commonroad", "commonroad", "*.xml"),
    "real-nuscenes": ("scenarionet", "scenarionet", "*.pkl"),
}
RECORD_DIR = ".imported"


def default_data_dir() -> Path:
    """../shared/data beside the checkout (or $NAVSIM_LITE_SHARED/data)."""
    shared = Path(os.environ.get("NAVSIM_LITE_SHARED", REPO_ROOT.parent / "shared"))
    return shared / "data"


@dataclass
class FileRecord:
    """What one source file produced."""

    file: str
    logs: dict[str, str]  # log name -> path relative to the scene set root (logs with surviving tokens)
    tokens: list[str]
    dropped: dict[str, int]
    human_off_drivable: list[str]
    human_overlapping: list[str]
    human_at_fault: list[str]  # overlaps NAVSIM's NC would blame on the ego (checks.AT_FAULT_KINDS)
    seconds: float


@dataclass
class SplitSummary:
    split: str
    files: list[FileRecord] = field(default_factory=list)

    @property
    def tokens(self) -> list[str]:
        return sorted(t for f in self.files for t in f.tokens)

    @property
    def dropped(self) -> Counter:
        return sum((Counter(f.dropped) for f in self.files), Counter())

    @property
    def num_logs(self) -> int:
        return sum(len(f.logs) for f in self.files)


def _write_json_atomic(path: Path, payload: dict) -> None:
    from navsim_lite.io.atomic import atomic_write

    with atomic_write(path) as stream:
        stream.write(json.dumps(payload, indent=1, sort_keys=True).encode("utf-8"))


def _inside(out: Path, relative: str) -> Path:
    """``out / relative``, checked to stay inside ``out`` before anything is written there (the log names
    of importers are sanitised; this holds whatever a future importer names its logs)."""
    path = out / relative
    if not path.resolve().is_relative_to(out.resolve()):
        raise InputError(f"--out {out}: log file {relative!r} would be written outside it; refusing")
    return path


def _check_split_name(split: str) -> None:
    if not split or safe_log_name(split) != split:
        raise InputError(f"--split {split!r}: use letters, digits, '-' and '_' only (it names a folder)")


def _check_unique_log_names(records: Sequence[FileRecord]) -> None:
    """Two source files whose logs share a name (two CommonRoad files with one benchmarkID, say) would
    write one .mcap over the other."""
    seen: dict[str, str] = {}
    for record in records:
        for name in record.logs:
            if name in seen and seen[name] != record.file:
                raise InputError(
                    f"{record.file} and {seen[name]} both hold log {name!r}; import them into separate --out folders"
                )
            seen[name] = record.file


def _record_path(out: Path, split: str, source: Path) -> Path:
    return out / RECORD_DIR / split / f"{source.name}.json"


def import_one(
    format_name: str,
    source: Path,
    out: Path,
    split: str,
    max_egos: int | None,
    keep_uncovered: bool = False,
    sensors: bool = False,
) -> FileRecord:
    """Convert one file, write its logs and its record; returns the record (worker entry point).

    Logs none of whose tokens survived the coverage check are written only with ``keep_uncovered``
    (for replay or sensors: an OpenScene log without its nuPlan map, say)."""
    from navsim_lite.io import write_log
    from navsim_lite.scenes.importers import import_file
    from navsim_lite.scenes.importers.checks import HumanCheck, check_human
    from navsim_lite.scenes.importers.mapping import MapIndex
    from navsim_lite.sensors import write_log_with_sensors

    writer = write_log_with_sensors if sensors else write_log
    start = time.perf_counter()
    imported = import_file(format_name, source, max_egos=max_egos)
    logs, tokens, dropped, check = {}, [], Counter(), HumanCheck()
    indices: dict[int, MapIndex] = {}
    for item in imported:
        dropped += item.dropped
        if not item.tokens and not keep_uncovered:  # no token of it survived: nothing to score
            continue
        relative = f"{split}/{item.log.name}.mcap"
        writer(item.log, _inside(out, relative))
        logs[item.log.name] = relative
        tokens += item.tokens
        if id(item.log.map) not in indices:  # the egos of one file share its map
            indices[id(item.log.map)] = MapIndex(item.log.map)
        index = indices[id(item.log.map)]
        check.merge(check_human(item.log, item.tokens, index))
    record = FileRecord(
        file=source.name,
        logs=logs,
        tokens=tokens,
        dropped=dict(sorted(dropped.items())),
        human_off_drivable=check.off_drivable,
        human_overlapping=check.overlapping,
        human_at_fault=check.at_fault,
        seconds=round(time.perf_counter() - start, 3),
    )
    _write_json_atomic(_record_path(out, split, source), record.__dict__)
    return record


def _finished(out: Path, split: str, source: Path) -> FileRecord | None:
    path = _record_path(out, split, source)
    if not path.is_file():
        return None
    record = FileRecord(**json.loads(path.read_text(encoding="utf-8")))
    return record if all((out / p).is_file() for p in record.logs.values()) else None


def import_files(
    format_name: str,
    files: Sequence[Path],
    out: Path,
    split: str,
    max_egos: int | None = None,
    workers: int = 1,
    on_file_done: Callable[[FileRecord], None] | None = None,
    keep_uncovered: bool = False,
    sensors: bool = False,
) -> SplitSummary:
    """Import ``files`` into the scene set at ``out`` as split ``split`` (resuming finished files)."""
    from navsim_lite.io import SceneSet

    _check_split_name(split)
    files = sorted(Path(f) for f in files)
    for f in files:
        if not f.is_file():
            raise InputError(f"{f}: no such file")
    out.mkdir(parents=True, exist_ok=True)
    summary = SplitSummary(split)
    pending = []
    for f in files:
        done = _finished(out, split, f)
        if done is None:
            pending.append(f)
        else:
            summary.files.append(done)
            if on_file_done:
                on_file_done(done)
    if workers > 1 and len(pending) > 1:
        with ProcessPoolExecutor(max_workers=workers) as pool:
            futures = [
                pool.submit(import_one, format_name, f, out, split, max_egos, keep_uncovered, sensors)
                for f in pending
            ]
            for future in futures:
                record = future.result()
                summary.files.append(record)
                if on_file_done:
                    on_file_done(record)
    else:
        for f in pending:
            record = import_one(format_name, f, out, split, max_egos, keep_uncovered, sensors)
            summary.files.append(record)
            if on_file_done:
                on_file_done(record)
    summary.files.sort(key=lambda r: r.file)
    _check_unique_log_names(summary.files)
    _update_index(SceneSet, out, [summary])
    return summary


def _update_index(scene_set_class, out: Path, summaries: list[SplitSummary]) -> None:
    """Add the summaries' logs and splits to the scene set index at ``out`` (other splits are kept)."""
    existing = scene_set_class(out) if (out / "index.json").is_file() else None
    scene_set = scene_set_class.create(out)
    if existing is not None:
        for name in existing.logs():
            scene_set.add_log(name, existing.log_path(name))
        for split in existing.splits():
            scene_set.set_split(split, existing.tokens(split))
        existing.close()
    for summary in summaries:
        for record in summary.files:
            for name, relative in sorted(record.logs.items()):
                scene_set.add_log(name, relative)
        scene_set.set_split(summary.split, summary.tokens)
    scene_set.write_index()


def real_sources(data_dir: Path) -> dict[str, tuple[str, list[Path]]]:
    """Format and files of each real split found under ``data_dir``."""
    found = {}
    for split, (format_name, folder, pattern) in REAL_SPLITS.items():
        files = sorted((data_dir / folder).glob(pattern))
        if files:
            found[split] = (format_name, files)
    if not found:
        raise InputError(
            f"no real data under {data_dir} (expected {', '.join(f'{v[1]}/{v[2]}' for v in REAL_SPLITS.values())})"
        )
    return found


def build_real(
    out: Path,
    data_dir: Path | None = None,
    max_egos: int | None = None,
    workers: int = 1,
    on_file_done: Callable[[FileRecord], None] | None = None,
) -> dict[str, SplitSummary]:
    """Build ``real-ngsim`` and ``real-nuscenes`` (whichever sources exist) into one scene set."""
    sources = real_sources(data_dir or default_data_dir())
    return {
        split: import_files(format_name, files, out, split, max_egos, workers, on_file_done)
        for split, (format_name, files) in sources.items()
    }
