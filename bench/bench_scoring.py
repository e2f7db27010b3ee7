"""Scorer speed beside official NAVSIM v1.1, on the parity cases and on realistic scenes exported as cases.

Rows: each case folder scored one scene at a time, the first time a scene is scored in two ways and once
more: "structures from its cache entry" (what eval does: the scene was written as a metric-cache entry,
with its scoring structures and object summaries, and read back, untimed; the timed call makes the
object rows and corners its searches reach and computes the metrics), "structures built in the call" (a
fresh scene: the timed call also builds the map's polygon bands, grid and centreline chunks and the
object summaries) and "scored before" (the same scene again: nothing is built). Then the
realistic folders batched in one `score_scenes` call, first time, both ways; then P proposals (default
8,192: P - 1 arcs + the PDM-Closed reference, EP normalised over the batch as PDM-Closed does) against the
scene with the most objects, first time (built in the call) and scored before. Loading an entry is timed
on its own (CPU time, printed below the table) and is in no row, as the official timing leaves out
unpickling its metric cache.

Where the official scorer is built (``--oracle DIR`` or ``$NAVSIM_ORACLE_DIR``: a folder with
``venv/bin/python`` and ``time_official.py``, see ../shared/oracle), it is timed on the same cases in the
same run, and each ratio is official time / ours; the P-proposal run also compares the official scores
with ours. Otherwise each ratio is against a figure recorded earlier on these machines, and says so.
The official scorer is never a dependency: it runs as a subprocess of its own venv.

Realistic cases come from `navsim-lite eval` runs through `navsim-lite scenes export-cases`, e.g.

    navsim-lite eval --agent constant_velocity --scenes SCENES --split real-nuscenes --limit 20 --out R
    navsim-lite scenes export-cases $(python -c "import json; print(*json.load(open('R/run.json'))['tokens'])") \\
        --plans R --out cases/real-nuscenes
    .venv/bin/python bench/bench_scoring.py cases/real-nuscenes cases/real-ngsim cases/synthetic --oracle ORACLE

Times are wall clock of one process on one core (numba and BLAS single-threaded); on a shared machine
compare ratios measured in one run, not absolute figures across runs. Each timed call is prepared as the
official timing prepares each case: a garbage collection, then the call's inputs made, then the call. A
folder's time, on both sides, is each case's best of ``--repeats`` summed, and each repeat times every
folder on both sides, one after the other, then the batches: the machine's slow spells last from
seconds to minutes, so timing all official repeats and then all of ours (as this script did before)
let one side meet a spell that the other missed (the official time per synthetic scene, per-case best of
7, was 26 ms in one run and 40 ms in the next). A batch or a proposal set is one call, its best of
``--repeats``.
"""

from __future__ import annotations

import argparse
import copy
import gc
import json
import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "NUMBA_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import numpy as np  # noqa: E402

PARITY_CASES = Path(__file__).resolve().parents[1] / ".." / "shared" / "parity" / "cases"
# Official pdm_score() seconds recorded by this script with the oracle on these machines (2026-12-20, the
# run in README: per parity case, per realistic case, for 8,192 proposals), used only where the official
# scorer is not built here. The machines are shared, so such figures move with the load (the same work
# measured 200 ms per realistic case and 218 s for 8,192 proposals at another time).
RECORDED_S = {"parity": 0.037, "realistic": 0.055, "proposals": 128.2}
RECORDED_PROPOSALS = 8192


def _load_cases(folder: Path) -> list[dict]:
    files = sorted(p for p in folder.glob("*.json") if not p.name.endswith(".out.json"))
    return [json.loads(p.read_text()) for p in files]


def _inputs(case: dict):
    from navsim_lite.scoring import ScoringScene

    scene = ScoringScene.from_case(case, case.get("name", "case"))
    plan = np.asarray(case["agent_trajectory"]["poses"], dtype=np.float64)[None]
    reference = np.asarray(case["pdm_closed_trajectory"]["poses"], dtype=np.float64)
    return scene, plan, reference


def _timed(fn) -> float:
    start = time.perf_counter()
    fn()
    return time.perf_counter() - start


class EntryScenes:
    """The case scenes as eval meets them: each written as a metric-cache entry (`save_entry`: the scene and
    its scoring structures) and read back (`load_entry`), so that its first scoring rebuilds nothing. The
    load is timed on its own (``load_s``), never inside a scoring row."""

    def __init__(self, parsed: list, folder: Path):
        from navsim_lite.cache.metric_cache import CacheEntry, save_entry

        self.paths = []
        for i, (scene, _, reference) in enumerate(parsed):
            path = folder / f"{i}.npz"
            save_entry(path, CacheEntry(scene.name, "bench", "navsim-v1.1", copy.deepcopy(scene), reference))
            self.paths.append(path)

    def load(self) -> tuple[list, float]:
        """The loaded scenes and the seconds (CPU) their loading took."""
        loaded = [self.load_one(i) for i in range(len(self.paths))]
        return [scene for scene, _ in loaded], sum(seconds for _, seconds in loaded)

    def load_one(self, index: int):
        """Scene ``index`` loaded, and the seconds (CPU) its loading took."""
        from navsim_lite.cache.metric_cache import load_entry

        start = time.process_time()
        scene = load_entry(self.paths[index]).scoring_scene
        return scene, time.process_time() - start


ONE_AT_A_TIME = ("entry", "scratch", "warm", "load")


def _one_at_a_time(parsed: list, entries: EntryScenes) -> dict[str, np.ndarray]:
    """Seconds per case ``(N,)`` for scoring each case alone, each prepared as the official timing prepares
    its cases (a garbage collection, then the case's inputs made, then the timed call): "entry", first time
    with the scene's structures from its cache entry, loaded just before (as eval loads a token's entry);
    "scratch", first time with the structures built in the call (a fresh copy of the parsed scene made
    just before: the parse is not timed, the per-scene packing is); "warm", the same scene again right
    after; and "load", loading the entries (CPU seconds)."""
    from navsim_lite.scoring import score_plans

    seconds = {kind: np.empty(len(parsed)) for kind in ONE_AT_A_TIME}
    for i, (scene, plans, reference) in enumerate(parsed):
        gc.collect()
        loaded, seconds["load"][i] = entries.load_one(i)
        seconds["entry"][i] = _timed(lambda s=loaded, p=plans, r=reference: score_plans(s, p, 0.5, r))
        gc.collect()
        fresh = copy.deepcopy(scene)
        for kind in ("scratch", "warm"):
            seconds[kind][i] = _timed(lambda s=fresh, p=plans, r=reference: score_plans(s, p, 0.5, r))
    return seconds


def _batched_cold(parsed: list, entries: EntryScenes | None = None) -> float:
    """Seconds for scoring all cases in one `score_scenes` call, first time: with the structures from the
    cache entries where ``entries`` are given, else built in the call."""
    from navsim_lite.scoring import score_scenes

    gc.collect()
    scenes, plans, references = zip(*copy.deepcopy(parsed), strict=True)
    if entries is not None:
        scenes = entries.load()[0]
    return _timed(lambda s=scenes, p=plans, r=references: score_scenes(list(s), list(p), list(r)))


def vocabulary(count: int) -> np.ndarray:
    """``(count, 8, 3)`` deterministic arc plans at 0.5 s: speeds 0-15 m/s, curvatures +-0.05 1/m."""
    rng = np.random.default_rng(0)
    speed = rng.uniform(0.0, 15.0, count)[:, None]
    curvature = rng.uniform(-0.05, 0.05, count)[:, None]
    t = np.arange(1, 9)[None, :] * 0.5
    heading = curvature * speed * t
    return np.stack([speed * t * np.cos(heading / 2), speed * t * np.sin(heading / 2), heading], axis=-1)


def _proposals(case: dict, plans: np.ndarray, repeats: int):
    """Cold and warm seconds for the PDM-Closed reference + ``plans`` in batch semantics, and the scores."""
    from navsim_lite.scoring import score_plans

    scene, _, reference = _inputs(case)
    cold = warm = np.inf
    for _ in range(repeats):
        gc.collect()
        fresh = copy.deepcopy(scene)
        start = time.perf_counter()
        result = score_plans(fresh, plans, 0.5, reference, semantics="batch", explain=False)
        cold = min(cold, time.perf_counter() - start)
        warm = min(
            warm,
            _timed(lambda s=fresh: score_plans(s, plans, 0.5, reference, semantics="batch", explain=False)),
        )
    scores = np.concatenate([result.reference.score, result.score])
    return cold, warm, scores


def _warm_up(cases: list[dict], folder: Path) -> None:
    """Run every timed path once, untimed, on every case (compiled kernels load on their first call, some
    only for explanations that few cases need; that is not a per-scene cost)."""
    parsed = [_inputs(case) for case in cases]
    _one_at_a_time(parsed, EntryScenes(parsed, folder))
    _batched_cold(parsed[:2])
    _proposals(cases[0], vocabulary(127), 1)  # enough points for the raster path


class Official:
    """The official scorer run as a subprocess of its own venv (time_official.py)."""

    def __init__(self, root: Path):
        self.root = root
        self.python = root / "venv" / "bin" / "python"

    @classmethod
    def find(cls, given: str | None) -> Official | None:
        root = given or os.environ.get("NAVSIM_ORACLE_DIR")
        if not root:
            return None
        official = cls(Path(root))
        if not (official.python.is_file() and (official.root / "time_official.py").is_file()):
            sys.exit(f"--oracle {root}: no venv/bin/python and time_official.py there (see ../shared/oracle)")
        return official

    def _run(self, *args: str) -> dict:
        with tempfile.TemporaryDirectory() as tmp:
            out = Path(tmp) / "official.json"
            subprocess.run(
                [str(self.python), str(self.root / "time_official.py"), *args, "--out", str(out)],
                check=True, stdout=subprocess.DEVNULL, env={**os.environ, "PYTHONPATH": ""},
            )  # fmt: skip
            return json.loads(out.read_text())

    def case_seconds(self, folder: Path) -> np.ndarray:
        """Official pdm_score() seconds of each of the folder's cases ``(N,)``, one run."""
        (run,) = self._run("cases", str(folder), "--repeats", "1")["repeats"]
        return np.array([per_case[0] for per_case in run])

    def proposals(self, case: dict, plans: np.ndarray) -> tuple[float, np.ndarray]:
        """Official seconds (plan conversion + simulation + scoring) and scores for the reference + plans."""
        with tempfile.TemporaryDirectory() as tmp:
            case_path, plans_path = Path(tmp) / "case.json", Path(tmp) / "plans.npz"
            case_path.write_text(json.dumps(case))
            np.savez(plans_path, plans=plans)
            count = len(plans) + 1
            out = self._run("proposals", str(case_path), str(plans_path), "--P", str(count), "--repeats", "1")
        block = out["P"][str(count)]
        run = block["runs"][0]
        return run["prep_s"] + run["simulate_s"] + run["score_s"], np.asarray(block["metrics"]["score"])


def _row(label: str, official_s: float, ours_s: float, recorded: bool) -> None:
    tag = " (official: recorded figure)" if recorded else ""
    print(f"| {label} | {_fmt(official_s)} | {_fmt(ours_s)} | x{official_s / ours_s:.1f}{tag} |")


def _fmt(seconds: float) -> str:
    return f"{seconds:.2f} s" if seconds >= 1 else f"{seconds * 1e3:.1f} ms"


def main() -> int:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("folders", nargs="*", type=Path, help="folders of realistic cases (export-cases)")
    parser.add_argument(
        "--oracle", help="official scorer folder (default: $NAVSIM_ORACLE_DIR; none: recorded)"
    )
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--proposals", type=int, default=8192, help="P of the many-proposal rows (0: skip)")
    args = parser.parse_args()
    official = Official.find(args.oracle)
    folders = [PARITY_CASES.resolve()] if PARITY_CASES.is_dir() else []
    folders += [folder.resolve() for folder in args.folders]
    if not folders:
        print(f"no cases: parity cases not found at {PARITY_CASES} and no folders given", file=sys.stderr)
        return 1
    print(
        f"{os.cpu_count()} CPUs, numpy {np.__version__}; official: {official.root if official else 'recorded figures'}"
    )
    scratch = Path(tempfile.mkdtemp(prefix="bench-scoring-"))
    _warm_up([case for folder in folders for case in _load_cases(folder)], scratch / "warm-up")
    kinds = {folder: "parity" if folder == PARITY_CASES.resolve() else "realistic" for folder in folders}
    cases = {folder: _load_cases(folder) for folder in folders}
    parsed = {folder: [_inputs(case) for case in cases[folder]] for folder in folders}
    entries = {folder: EntryScenes(parsed[folder], scratch / folder.name) for folder in folders}
    realistic = [case for folder in folders if kinds[folder] == "realistic" for case in cases[folder]]
    realistic_parsed = [one for folder in folders if kinds[folder] == "realistic" for one in parsed[folder]]
    batch_entries = EntryScenes(realistic_parsed, scratch / "batched") if realistic else None
    # Each repeat times every folder on both sides, one after the other, then the batches, so that both
    # sides and every row meet the machine's slow spells alike; each case keeps its best repeat.
    official_s = {folder: np.full(len(cases[folder]), np.inf) for folder in folders}
    ours = {
        folder: {kind: np.full(len(cases[folder]), np.inf) for kind in ONE_AT_A_TIME} for folder in folders
    }
    batched = {"entries": np.inf, "built": np.inf}
    for repeat in range(args.repeats):
        for folder in folders:
            if official:
                official_s[folder] = np.minimum(official_s[folder], official.case_seconds(folder))
            for kind, seconds in _one_at_a_time(parsed[folder], entries[folder]).items():
                ours[folder][kind] = np.minimum(ours[folder][kind], seconds)
        if realistic:
            batched["entries"] = min(batched["entries"], _batched_cold(realistic_parsed, batch_entries))
            batched["built"] = min(batched["built"], _batched_cold(realistic_parsed))
        print(f"repeat {repeat + 1} of {args.repeats} done", file=sys.stderr, flush=True)
    print("| work | official | navsim-lite | ratio |\n|---|---|---|---|")
    recorded = official is None
    for folder in folders:
        count = len(cases[folder])
        official_case = RECORDED_S[kinds[folder]] if recorded else float(official_s[folder].sum()) / count
        mine = {kind: float(seconds.sum()) / count for kind, seconds in ours[folder].items()}
        name = f"{folder.name}: {count} {kinds[folder]} scenes, per scene"
        _row(
            f"{name}, first time scored, structures from its cache entry (eval)",
            official_case,
            mine["entry"],
            recorded,
        )
        _row(
            f"{name}, first time scored, structures built in the call",
            official_case,
            mine["scratch"],
            recorded,
        )
        _row(f"{name}, scored before", official_case, mine["warm"], recorded)
    if realistic:
        realistic_official = (
            RECORDED_S["realistic"] * len(realistic)
            if recorded
            else sum(float(official_s[folder].sum()) for folder in folders if kinds[folder] == "realistic")
        )
        for label, key in (
            ("structures from the cache entries", "entries"),
            ("structures built in the call", "built"),
        ):
            _row(f"{len(realistic)} realistic scenes batched, first time, {label}, per scene",
                 realistic_official / len(realistic), batched[key] / len(realistic), recorded)  # fmt: skip
    loads = [
        f"{folder.name} {_fmt(float(ours[folder]['load'].sum()) / len(cases[folder]))}" for folder in folders
    ]
    print(f"\nLoading a cache entry (CPU, per scene; in no row above): {', '.join(loads)}.")
    if args.proposals and realistic:
        case = max(realistic, key=lambda c: len({o["token"] for frame in c["observations"] for o in frame}))
        plans = vocabulary(args.proposals - 1)
        cold, warm, ours = _proposals(case, plans, args.repeats)
        if official:
            official_s, theirs = official.proposals(case, plans)
            print(f"<!-- {args.proposals} proposals: max |official - ours| score {np.abs(theirs - ours).max():.1e}, "
                  f"{int((np.abs(theirs - ours) > 1e-9).sum())} differ by more than 1e-9 -->")  # fmt: skip
        else:
            official_s = RECORDED_S["proposals"] * args.proposals / RECORDED_PROPOSALS
        objects = len({o["token"] for frame in case["observations"] for o in frame})
        label = f"{args.proposals:,} proposals, {case['name']} ({objects} objects, {len(case['map']['polygons'])} polygons)"
        _row(f"{label}, first time, structures built in the call", official_s, cold, official is None)
        _row(f"{label}, scored before", official_s, warm, official is None)
    shutil.rmtree(scratch, ignore_errors=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
