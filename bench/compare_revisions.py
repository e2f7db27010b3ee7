"""Our scorer against itself: two checkouts (say main and a branch) timed call by call on the same cases.

    python bench/compare_revisions.py A_PYTHON B_PYTHON CASES... [--rounds 6] [--proposals 8192]

Each side is a worker process of the given interpreter (a checkout's ``.venv/bin/python``, whose editable
install decides which navsim-lite it imports: `git worktree add ../base main`, then a venv there with
``pip install -e .``). Every timed call goes to both sides, one after the other, which side first
alternating, so that both meet the machine's slow spells alike (they last from seconds to minutes); each
call keeps its best of ``--rounds`` (and its median), and a row sums the calls' bests (medians). Rows:
per scene, first time from its cache entry (what eval pays per token) and scored before (right after),
and all the cases in one `score_scenes` call, first time from the entries; one call each, P proposals (P
- 1 arcs of `bench_scoring.vocabulary` + the PDM-Closed reference, batch semantics, no explanations)
against the case with the most objects, first time and scored before. A first-time call is prepared as `bench_scoring.py`
prepares its own: a garbage collection, then the inputs (an entry loaded, a scene copied), then the call.
Every call's scores are compared between the sides: a difference stops the script (exit 1).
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

sys.path.insert(0, str(Path(__file__).resolve().parent))
import bench_scoring  # noqa: E402


class Worker:
    """One side's cases, scored on request (``run(call)``: seconds and the scores)."""

    def __init__(self, folders: list[Path], proposals: int, scratch: Path):
        from navsim_lite.scoring import score_plans, score_scenes

        self.score_plans, self.score_scenes = score_plans, score_scenes
        cases = [case for folder in folders for case in bench_scoring._load_cases(folder)]
        self.parsed = [bench_scoring._inputs(case) for case in cases]
        self.entries = bench_scoring.EntryScenes(self.parsed, scratch)
        self.warm = {}
        most = max(range(len(cases)), key=lambda i: len(self.parsed[i][0].observations.tokens))
        self.crowded = self.parsed[most]
        self.plans = bench_scoring.vocabulary(proposals - 1) if proposals else None

    def run(self, call: str, index: int) -> tuple[float, list[float]]:
        if call not in ("warm", "proposals-warm"):  # scored before: right after, as bench_scoring times it
            gc.collect()
        if call in ("entry", "warm"):
            if call == "entry":  # the scene that "warm" scores again
                self.warm[index] = self.entries.load_one(index)[0]
            scene, (_, plan, reference) = self.warm[index], self.parsed[index]
            return self._timed(lambda: self.score_plans(scene, plan, 0.5, reference))
        if call == "batch":
            scenes = self.entries.load()[0]
            _, plans, references = zip(*self.parsed, strict=True)
            return self._timed(lambda: self.score_scenes(scenes, list(plans), list(references)))
        scene, _, reference = self.crowded
        if call == "proposals":
            self.warm["proposals"] = copy.deepcopy(scene)
        scene = self.warm["proposals"]
        return self._timed(
            lambda: self.score_plans(scene, self.plans, 0.5, reference, semantics="batch", explain=False)
        )

    @staticmethod
    def _timed(fn) -> tuple[float, list[float]]:
        start = time.perf_counter()
        result = fn()
        seconds = time.perf_counter() - start
        results = result if isinstance(result, list) else [result]
        scores = [float(v) for one in results for v in (*one.reference.score, *one.score)]
        return seconds, scores


def _serve(folders: list[Path], proposals: int, scratch: Path) -> None:
    worker = Worker(folders, proposals, scratch)
    print(json.dumps({"cases": len(worker.parsed)}), flush=True)
    for line in sys.stdin:
        call, index = json.loads(line)
        seconds, scores = worker.run(call, index)
        print(json.dumps([seconds, scores]), flush=True)


class Side:
    def __init__(self, python: str, folders: list[Path], proposals: int, scratch: Path):
        self.process = subprocess.Popen(
            [python, __file__, "--serve", str(scratch), "--proposals", str(proposals), *map(str, folders)],
            stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True,
        )  # fmt: skip
        self.cases = json.loads(self.process.stdout.readline())["cases"]

    def run(self, call: str, index: int) -> tuple[float, list[float]]:
        self.process.stdin.write(json.dumps([call, index]) + "\n")
        self.process.stdin.flush()
        seconds, scores = json.loads(self.process.stdout.readline())
        return seconds, scores


ROWS = ("entry", "warm", "batch", "proposals", "proposals-warm")


def main() -> int:
    parser = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    parser.add_argument("pythons", nargs=2, help="the two sides' interpreters (A, B)")
    parser.add_argument("folders", nargs="+", type=Path, help="case folders (export-cases)")
    parser.add_argument("--rounds", type=int, default=6)
    parser.add_argument("--proposals", type=int, default=8192, help="P of the proposal rows (0: skip)")
    parser.add_argument("--only", nargs="+", choices=ROWS, default=ROWS, help="the rows to time")
    args = parser.parse_args()
    scratch = Path(tempfile.mkdtemp(prefix="compare-revisions-"))
    sides = [
        Side(python, args.folders, args.proposals, scratch / name)
        for python, name in zip(args.pythons, "AB", strict=True)
    ]
    cases = sides[0].cases
    rows = [row for row in ROWS if row in args.only and (args.proposals or not row.startswith("proposals"))]
    # a scene scored before is one scored first in the same round, and so are the proposals
    needed = {"warm": "entry", "proposals-warm": "proposals"}
    timed = [row for row in ROWS if row in rows or row in {needed.get(r) for r in rows}]
    calls = [(row, i) for row in timed for i in (range(cases) if row in ("entry", "warm") else [0])]
    seconds = np.full((args.rounds, 2, len(calls)), np.inf)
    for round_ in range(args.rounds):
        for c, call in enumerate(calls):
            scores = {}
            for side in (0, 1) if (round_ + c) % 2 == 0 else (1, 0):
                seconds[round_, side, c], scores[side] = sides[side].run(*call)
            if scores[0] != scores[1]:
                print(f"{call}: the two sides' scores differ: {scores[0][:4]} ... / {scores[1][:4]} ...")
                return 1
        print(f"round {round_ + 1} of {args.rounds} done", file=sys.stderr, flush=True)
    shutil.rmtree(scratch, ignore_errors=True)
    print(
        f"A: {args.pythons[0]}, B: {args.pythons[1]}; each call's best of {args.rounds} (and median), summed"
    )
    print("| row | A | B | B / A | A median | B median | B / A |\n|---|---|---|---|---|---|---|")
    for row in rows:
        chosen = [c for c, call in enumerate(calls) if call[0] == row]
        per = cases if row in ("entry", "warm", "batch") else 1
        unit = "per scene" if per > 1 else "one call"
        line = f"| {row} ({unit}) |"
        for summary in (np.min, np.median):
            a, b = (summary(seconds[:, side, chosen], axis=0).sum() / per * 1e3 for side in (0, 1))
            line += f" {a:.3f} ms | {b:.3f} ms | {b / a:.3f} |"
        print(line)
    return 0


if __name__ == "__main__":
    if len(sys.argv) > 1 and sys.argv[1] == "--serve":
        parser = argparse.ArgumentParser()
        parser.add_argument("--serve", type=Path)
        parser.add_argument("--proposals", type=int)
        parser.add_argument("folders", nargs="+", type=Path)
        served = parser.parse_args()
        _serve(served.folders, served.proposals, served.serve)
    else:
        sys.exit(main())
