"""Score an agent on every token of a scene source.

Tokens are sorted and cut into fixed chunks (``chunk_size``, independent of the worker count); a chunk is
the agent's batch and the unit of work, of resumption and of the part files. Because each token's seed
is a hash of (run seed, token) and each chunk's batch is the same whatever worker runs it, results are
bit-identical for 1 or N workers, local or on Ray, interrupted and resumed or not.

A failure of the agent or the scorer on one token makes that token's row invalid (with the message); the
run goes on. So does a chunk whose worker dies or that overruns its deadline (``token_timeout_s`` per
token): its tokens are failed with the reason (`navsim_lite.evaluation.pool`). Ctrl-C stops the run with
`Interrupted`, the finished chunks saved for ``resume``.
"""

from __future__ import annotations

import contextlib
import signal
import threading
import time
import traceback
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal, Protocol

import numpy as np

import navsim_lite
from navsim_lite.agent import Agent, Trajectory, token_seed
from navsim_lite.errors import InputError, Interrupted
from navsim_lite.evaluation import plan_metrics, pool, results
from navsim_lite.evaluation.sources import SceneSource
from navsim_lite.registry import AgentSpec, config_to_dict
from navsim_lite.scene import Scene


class Scorer(Protocol):
    """Scores one token's plan: returns NAVSIM's sub-score columns, ``score`` and explanation columns.

    A scorer may also have ``score_modes(scene, modes (K, N, 3), interval_s) -> (K,)``, the PDMS of each of
    a multi-modal agent's modes in one batch; without it the runner scores the modes one by one."""

    profile: str
    version: str

    def score(self, scene: Scene, trajectory: Trajectory) -> dict[str, Any]: ...


ScorerFactory = Callable[[], Scorer]  # picklable: each worker builds its own scorer
DEFAULT_TOKEN_TIMEOUT_S = 60.0
# What an agent's code may raise and still cost only its token: SystemExit and KeyboardInterrupt too (a
# plugin calling sys.exit), as Ctrl-C reaches the runner as `_StopRequested` instead.
AGENT_ERRORS = (Exception, SystemExit, KeyboardInterrupt)


@dataclass(frozen=True)
class EvaluationConfig:
    agent: AgentSpec
    source: Any  # a SceneSource
    scorer_factory: Any  # a ScorerFactory
    out_dir: Path
    seed: int = 0
    workers: int = 1
    backend: Literal["local", "ray"] = "local"
    resume: bool = False
    chunk_size: int = 16
    progress: bool = True
    limit: int | None = None  # evaluate only the first N tokens (smoke runs)
    token_timeout_s: float = DEFAULT_TOKEN_TIMEOUT_S  # a chunk may take this long per token
    # Run the agent in a worker process even with one worker, so that a crash of the agent's process
    # (os._exit, a segfault) costs only its chunk; more than one worker are always processes. The CLI, whose
    # agents are foreign code, always isolates. The library does not by default, for what a spawned worker
    # asks of its caller: a fixed start-up cost (constant_velocity on the bundled mini split, 108 tokens:
    # 4.3 s in process, 9.8 s isolated, on 2 busy cores), a main module guarded by ``if __name__ ==
    # "__main__"``, and an agent the worker can import (a class defined in a notebook or ``python -c``, as
    # ``__main__:Name``, is not). In process, a hang still times out (SIGALRM, on the main thread) and an
    # exception, SystemExit or KeyboardInterrupt still fails its token only; os._exit ends the caller.
    isolate: bool = False


@dataclass(frozen=True)
class ChunkJob:
    index: int
    tokens: tuple[str, ...]
    agent: AgentSpec
    source: Any
    scorer_factory: Any
    seed: int


@dataclass
class ChunkResult:
    index: int
    rows: list[dict[str, Any]]
    agent_s: float
    scoring_s: float
    scorer: dict[str, str] = field(default_factory=dict)
    plans: dict[str, list] = field(default_factory=dict)  # token -> driven poses (N, 3) as lists


# --- the work of one chunk (runs in the worker) -----------------------------------------------------------
class ChunkWorker:
    """Holds one built agent, source and scorer, so that a worker initialises them once, not per chunk."""

    def __init__(self, agent: AgentSpec, source: SceneSource, scorer_factory: ScorerFactory):
        self.agent: Agent = agent.build()
        self.source = source
        self.scorer: Scorer = scorer_factory()

    def run(self, job: ChunkJob) -> ChunkResult:
        rows: dict[str, dict[str, Any]] = {}
        plans_out: dict[str, list] = {}
        inputs, scenes, tokens = [], [], []
        for token in job.tokens:
            try:  # the scorer needs the scene anyway: read it once, cut the agent's input from it
                scene = self.source.scene(token)
                inputs.append(scene.agent_input(self.agent.sensors))  # only the sensors it declares
                scenes.append(scene)
                tokens.append(token)
            except Exception as error:
                rows[token] = results.invalid_row(token, f"loading the scene failed: {_describe(error)}")
        started = time.perf_counter()
        plans = self._plans(tokens, inputs, scenes if self.agent.requires_scene else None, job.seed)
        agent_s = time.perf_counter() - started
        started = time.perf_counter()
        for token, scene, plan in zip(tokens, scenes, plans, strict=True):
            if isinstance(plan, str):
                rows[token] = results.invalid_row(token, f"agent failed: {plan}")
                continue
            plans_out[token] = plan.poses.tolist()
            try:
                row = {"token": token, "valid": True, **self.scorer.score(scene, plan)}
                row["valid"] = bool(row.get("valid", True))
                if plan.modes is not None and row["valid"]:
                    mode_scores = self._mode_scores(scene, plan)
                    row.update(plan_metrics.mode_columns(row["score"], mode_scores, plan.modes))
            except Exception:
                rows[token] = results.invalid_row(token, f"scoring failed: {_describe_current()}")
                continue
            if not self.agent.requires_scene:  # a privileged agent may replay the human future itself
                row.update(
                    plan_metrics.displacement_errors(plan.poses, plan.interval_s, scene.future_trajectory())
                )
            rows[token] = row
        scoring_s = time.perf_counter() - started
        scorer = _scorer_identity(self.scorer)
        return ChunkResult(job.index, [rows[t] for t in job.tokens], agent_s, scoring_s, scorer, plans_out)

    def _mode_scores(self, scene: Scene, plan: Trajectory) -> np.ndarray:
        """PDMS ``(K,)`` of every mode: one batched call where the scorer has one, else mode by mode."""
        if hasattr(self.scorer, "score_modes"):
            return np.asarray(self.scorer.score_modes(scene, plan.modes, plan.interval_s), dtype=np.float64)
        return np.array(
            [self.scorer.score(scene, Trajectory(m, plan.interval_s))["score"] for m in plan.modes]
        )

    def _plans(self, tokens, inputs, scenes, seed) -> list[Trajectory | str]:
        """One plan per token, or the error message of that token. The batch is tried first; when it
        fails, each token alone, so one bad token costs only its own row."""
        if not tokens:
            return []
        seeds = [token_seed(seed, t) for t in tokens]
        try:
            return self._checked(self.agent.compute_trajectory(inputs, scenes, seeds), len(tokens))
        except AGENT_ERRORS:
            if len(tokens) == 1:
                return [_describe_current()]
        plans: list[Trajectory | str] = []
        for i in range(len(tokens)):
            try:
                one = self.agent.compute_trajectory(
                    [inputs[i]], None if scenes is None else [scenes[i]], [seeds[i]]
                )
                plans.extend(self._checked(one, 1))
            except AGENT_ERRORS:
                plans.append(_describe_current())
        return plans

    def _checked(self, plans, expected: int) -> list[Trajectory]:
        plans = list(plans)
        if len(plans) != expected:
            raise ValueError(f"compute_trajectory returned {len(plans)} trajectories for {expected} inputs")
        for plan in plans:
            if not isinstance(plan, Trajectory):
                raise TypeError(f"compute_trajectory returned a {type(plan).__name__}, expected Trajectory")
            plan.validate()  # again: the agent may have written into the arrays after building the plan
        return plans


def _describe(error: BaseException) -> str:
    return f"{type(error).__name__}: {error}"


def _describe_current() -> str:
    """The current exception with the innermost frame, so a plugin author sees where it happened."""
    import sys

    error = sys.exc_info()[1]
    frames = traceback.extract_tb(error.__traceback__)
    where = f" (at {Path(frames[-1].filename).name}:{frames[-1].lineno})" if frames else ""
    return _describe(error) + where


@dataclass(frozen=True)
class _BuildChunkWorker:
    """Picklable: builds a worker process's `ChunkWorker`, one numeric thread per process."""

    agent: AgentSpec
    source: Any
    scorer_factory: Any

    def __call__(self) -> ChunkWorker:
        _limit_threads(1)
        worker = ChunkWorker(self.agent, self.source, self.scorer_factory)
        _limit_threads(1)  # again: building the agent may have imported torch
        return worker


def failed_chunk(job: ChunkJob, reason: str) -> ChunkResult:
    """A chunk whose worker died or timed out: every token failed with ``reason``."""
    return ChunkResult(job.index, [results.invalid_row(t, reason) for t in job.tokens], 0.0, 0.0)


def _limit_threads(threads: int) -> None:
    """Workers share the machine's cores: one numeric thread each unless told otherwise."""
    import os
    import sys

    for var in ("OMP_NUM_THREADS", "MKL_NUM_THREADS", "OPENBLAS_NUM_THREADS"):
        os.environ.setdefault(var, str(threads))
    if "torch" in sys.modules:
        sys.modules["torch"].set_num_threads(threads)


# --- backends ------------------------------------------------------------------------------------------
def _run_local(
    jobs: Sequence[ChunkJob], config: EvaluationConfig, worker: ChunkWorker
) -> Iterator[ChunkResult]:
    if not jobs:
        return
    if config.workers <= 1 and not config.isolate:
        for job in jobs:
            yield _run_with_deadline(worker, job, config.token_timeout_s)
        return
    workers = pool.WorkerPool(
        max(config.workers, 1),
        _BuildChunkWorker(config.agent, config.source, config.scorer_factory),
        config.token_timeout_s,
        failed_chunk,
    )
    yield from workers.run(jobs)


class _ChunkTimedOut(BaseException):
    """Raised by SIGALRM inside an in-process chunk; a BaseException, so agent code does not catch it."""


def _run_with_deadline(worker: ChunkWorker, job: ChunkJob, token_timeout_s: float) -> ChunkResult:
    """Run a chunk in this process; past its deadline (SIGALRM, where this is the main thread) its tokens
    are failed, as a worker process's would be."""
    if not (hasattr(signal, "setitimer") and threading.current_thread() is threading.main_thread()):
        return worker.run(job)

    running = True

    def alarm(signum, frame):
        if running:  # a signal delivered just after the chunk finished is ignored
            raise _ChunkTimedOut

    previous = signal.signal(signal.SIGALRM, alarm)
    signal.setitimer(signal.ITIMER_REAL, pool.chunk_deadline_s(token_timeout_s, len(job.tokens)))
    try:
        return worker.run(job)
    except _ChunkTimedOut:
        return failed_chunk(job, pool.timed_out_reason(token_timeout_s, len(job.tokens)))
    finally:
        running = False
        signal.setitimer(signal.ITIMER_REAL, 0)
        signal.signal(signal.SIGALRM, previous)


def _run_ray(
    jobs: Sequence[ChunkJob], config: EvaluationConfig, worker: ChunkWorker
) -> Iterator[ChunkResult]:
    """The same chunks on Ray actors (one per worker, each initialising the agent once). Connects to the
    cluster Ray finds (``RAY_ADDRESS`` or one already initialised in this process), else starts a local
    one. An actor that dies or overruns its chunk's deadline is replaced and its chunk failed, as with
    local workers."""
    try:
        import ray
    except ImportError:
        raise InputError("--backend ray: ray is not installed (pip install 'navsim-lite[ray]')") from None
    if not jobs:
        return
    started_here = not ray.is_initialized()
    if started_here:
        ray.init(num_cpus=None if _ray_address_set() else max(config.workers, 1), log_to_driver=False)
    actor_class = ray.remote(num_cpus=1, max_restarts=0)(_RayChunkWorker)

    def start_actor():
        return actor_class.remote(config.agent, config.source, config.scorer_factory)

    pending = list(reversed(jobs))
    running: dict[Any, tuple[Any, ChunkJob, float]] = {}  # result ref -> (actor, job, deadline)
    idle = [start_actor() for _ in range(min(max(config.workers, 1), len(jobs)))]
    try:
        while pending or running:
            while idle and pending:
                actor, job = idle.pop(), pending.pop()
                deadline = time.monotonic() + pool.chunk_deadline_s(config.token_timeout_s, len(job.tokens))
                running[actor.run.remote(job)] = (actor, job, deadline)
            wait_s = max(0.0, min(d for _, _, d in running.values()) - time.monotonic())
            finished, _ = ray.wait(list(running), num_returns=1, timeout=wait_s)
            for ref in finished:
                actor, job, _ = running.pop(ref)
                try:
                    yield ray.get(ref)
                    idle.append(actor)
                except ray.exceptions.RayActorError as error:
                    yield failed_chunk(job, f"worker died: {type(error).__name__}")
                    idle.append(start_actor())
            now = time.monotonic()
            for ref, (actor, job, deadline) in list(running.items()):
                if now >= deadline:
                    del running[ref]
                    ray.kill(actor)
                    yield failed_chunk(job, pool.timed_out_reason(config.token_timeout_s, len(job.tokens)))
                    idle.append(start_actor())
    finally:
        for actor in [*idle, *(actor for actor, _, _ in running.values())]:
            ray.kill(actor)
        if started_here:
            ray.shutdown()


def _ray_address_set() -> bool:
    import os

    return bool(os.environ.get("RAY_ADDRESS"))


class _RayChunkWorker:
    def __init__(self, agent: AgentSpec, source: SceneSource, scorer_factory: ScorerFactory):
        _limit_threads(1)
        self.worker = ChunkWorker(agent, source, scorer_factory)
        _limit_threads(1)  # again: building the agent may have imported torch

    def run(self, job: ChunkJob) -> ChunkResult:
        return self.worker.run(job)


BACKENDS = {"local": _run_local, "ray": _run_ray}


# --- the run -------------------------------------------------------------------------------------------
def _manifest(config: EvaluationConfig, tokens: Sequence[str], scorer: Scorer) -> dict[str, Any]:
    """What a resumed run must share with the run it continues: everything that changes a score. The
    metric cache's entries are keyed by scene content, scorer version and profile, so with the scene
    source and the scorer's profile and version the manifest pins the cache key too."""
    return {
        "agent": config.agent.agent,
        "overrides": [list(kv) for kv in config.agent.overrides],
        "checkpoint": None
        if config.agent.checkpoint is None
        else str(Path(config.agent.checkpoint).resolve()),
        "checkpoint_sha256": _checkpoint_sha256(config.agent.checkpoint),
        "source": config.source.describe(),
        "scorer": _scorer_identity(scorer),
        "seed": config.seed,
        "chunk_size": config.chunk_size,
        "tokens": list(tokens),
    }


def _scorer_identity(scorer: Scorer) -> dict[str, str]:
    return {"profile": str(scorer.profile), "version": str(scorer.version)}


def _checkpoint_sha256(checkpoint: Path | None) -> str | None:
    """Identifies the weights whatever their path: runs of one agent that differ only in their checkpoint
    are training-seed replicas for `navsim-lite report table --seeds-group-by agent`."""
    if checkpoint is None or not Path(checkpoint).is_file():
        return None
    return results.file_sha256(checkpoint)


def _split_identity(source: SceneSource, tokens: Sequence[str]) -> dict[str, Any]:
    """``split_fingerprint``: the digest of the scored tokens and of their logs' content (as train.json's;
    None for a source without files, such as in-memory logs); ``split_canonical``: whether they are the
    canonical split the run names (`navsim_lite.scenes.canonical`), whichever folder they were read from."""
    if not hasattr(source, "log_path"):
        return {"split_fingerprint": None, "split_canonical": False}
    from navsim_lite.io.fingerprint import split_fingerprint
    from navsim_lite.scenes.canonical import is_canonical

    fingerprint = split_fingerprint(source, tokens)
    split = source.describe().get("split")
    return {"split_fingerprint": fingerprint, "split_canonical": is_canonical(split, fingerprint)}


def _weights_in_use(agent: Agent) -> dict[str, Any]:
    """For an agent with shipped weights: the runtime and the file it ran (the shipped model.onnx, or a
    torch checkpoint) with its sha256; nothing for other agents."""
    weights = getattr(agent, "weights", None)
    if weights is None:
        return {}
    return {
        "runtime": agent.runtime_in_use,
        "weights": str(weights),
        "weights_sha256": _checkpoint_sha256(weights),
    }


def _part_path(out_dir: Path, index: int) -> Path:
    return out_dir / results.PARTS_DIR / f"chunk-{index:06d}.json"


_PART_FIELDS = {
    "rows": list,
    "agent_s": (int, float),
    "scoring_s": (int, float),
    "scorer": dict,
    "plans": dict,
}


def _load_done(
    out_dir: Path, chunks: Sequence[tuple[str, ...]], scorer: dict[str, str]
) -> dict[int, ChunkResult]:
    """The finished chunks' part files, each checked against the run: its rows are the chunk's tokens in
    order, and it was scored by this scorer (a chunk whose worker died or timed out has none)."""
    done = {}
    for index, tokens in enumerate(chunks):
        path = _part_path(out_dir, index)
        if not path.is_file():
            continue
        payload = results.read_json_object(path, _PART_FIELDS)
        rows = payload["rows"]
        found = [row.get("token") if isinstance(row, dict) else row for row in rows]
        if found != list(tokens):
            raise InputError(
                f"--resume: {path}: holds rows for {_short(found)}, expected the chunk's tokens "
                f"{_short(list(tokens))}; remove the file to score the chunk again"
            )
        if payload["scorer"] and payload["scorer"] != scorer:
            raise InputError(
                f"--resume: {path}: was scored by {payload['scorer']}, this run's scorer is {scorer}"
            )
        unknown = sorted(set(payload["plans"]) - set(tokens))
        if unknown:
            raise InputError(f"--resume: {path}: holds plans of tokens outside its chunk ({unknown[0]!r})")
        done[index] = ChunkResult(
            index, rows, payload["agent_s"], payload["scoring_s"], payload["scorer"], payload["plans"]
        )
    return done


def _prepare_run_dir(config: EvaluationConfig, manifest: dict[str, Any]) -> None:
    out = Path(config.out_dir)
    manifest_path = out / results.MANIFEST_FILE
    if manifest_path.exists():
        if not config.resume:
            raise InputError(
                f"--out {out}: already holds a run; pass --resume to continue it or choose another folder"
            )
        previous = results.read_json_object(manifest_path)
        for key, value in manifest.items():
            if previous.get(key) != value:
                raise InputError(
                    f"--resume {out}: {key} differs from the interrupted run "
                    f"({_short(previous.get(key))} there, {_short(value)} now)"
                )
        return
    if out.exists() and any(out.iterdir()) and not config.resume:
        raise InputError(f"--out {out}: folder is not empty; choose another folder")
    results.atomic_write_json(manifest_path, manifest)


def _write_part(out: Path, result: ChunkResult) -> None:
    results.atomic_write_json(
        _part_path(out, result.index),
        {
            "rows": result.rows,
            "agent_s": result.agent_s,
            "scoring_s": result.scoring_s,
            "scorer": result.scorer,
            "plans": result.plans,
        },
    )


class _StopRequested(BaseException):
    """Ctrl-C during a run. Not a KeyboardInterrupt: an agent's own KeyboardInterrupt fails its token only,
    this one ends the run."""


@contextlib.contextmanager
def _stop_on_ctrl_c():
    """While the run goes, SIGINT raises `_StopRequested` (where this is the main thread)."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return

    def stop(signum, frame):
        raise _StopRequested

    previous = signal.signal(signal.SIGINT, stop)
    try:
        yield
    finally:
        signal.signal(signal.SIGINT, previous)


def _short(value: Any) -> str:
    text = repr(value)
    return text if len(text) < 80 else text[:77] + "..."


def evaluate(
    config: EvaluationConfig, on_chunk: Callable[[ChunkResult], None] | None = None
) -> dict[str, Any]:
    """Run (or resume) an evaluation; returns the summary that is also written to summary.json."""
    if config.backend not in BACKENDS:
        raise InputError(f"--backend {config.backend!r}: expected one of {', '.join(BACKENDS)}")
    if config.chunk_size < 1:
        raise InputError(f"chunk_size is {config.chunk_size}, expected >= 1")
    if not 0 < config.token_timeout_s < float("inf"):
        raise InputError(f"--token-timeout {config.token_timeout_s}: expected a finite number of seconds > 0")
    started = time.perf_counter()
    agent_class = config.agent.agent_class()
    agent_config = config.agent.config()  # fails fast on a bad --set before any worker starts
    tokens = config.source.tokens()
    if config.limit is not None:
        tokens = tokens[: config.limit]
    if not tokens:
        raise InputError(f"no tokens to evaluate in {config.source.describe()['scenes']}")
    out = Path(config.out_dir)
    # built here first, also for N workers: a bad checkpoint or config fails before the run folder exists
    local_worker = ChunkWorker(config.agent, config.source, config.scorer_factory)
    manifest = _manifest(config, tokens, local_worker.scorer)
    _prepare_run_dir(config, manifest)

    chunks = [tuple(tokens[i : i + config.chunk_size]) for i in range(0, len(tokens), config.chunk_size)]
    done = _load_done(out, chunks, manifest["scorer"])
    jobs = [
        ChunkJob(i, chunk, config.agent, config.source, config.scorer_factory, config.seed)
        for i, chunk in enumerate(chunks)
        if i not in done
    ]
    resumed = len(done)
    progress = _Progress(len(tokens), config.progress, agent_class.name or config.agent.agent)
    try:
        with progress, _stop_on_ctrl_c():
            for result in done.values():
                progress.advance(result.rows)
            for result in BACKENDS[config.backend](jobs, config, local_worker):
                _write_part(out, result)
                done[result.index] = result
                progress.advance(result.rows)
                if on_chunk is not None:
                    on_chunk(result)
    except (_StopRequested, KeyboardInterrupt):
        scored = sum(len(result.rows) for result in done.values())
        raise Interrupted(
            f"{scored} of {len(tokens)} tokens scored and saved in {out}", out_dir=out
        ) from None

    rows = [row for index in range(len(chunks)) for row in done[index].rows]
    results.atomic_write_text(out / results.SCORES_FILE, results.scores_csv(rows))
    plans = {token: poses for index in range(len(chunks)) for token, poses in done[index].plans.items()}
    results.write_plans(out / results.PLANS_FILE, plans)
    scorer = next((r.scorer for r in done.values() if r.scorer), {})
    summary = {
        "agent": agent_class.name or config.agent.agent,
        "agent_reference": config.agent.agent,
        **{k: v for k, v in config.source.describe().items()},
        **results.summarize(rows),
        "scorer": scorer,
        "seed": config.seed,
        "token_seed": "blake2b-64(f'{seed}:{token}') & (2**63 - 1)",
        "chunk_size": config.chunk_size,
        "workers": config.workers,
        "backend": config.backend,
        "resumed_chunks": resumed,
        "durations": {
            "wall_s": time.perf_counter() - started,
            "agent_s": sum(r.agent_s for r in done.values()),
            "scoring_s": sum(r.scoring_s for r in done.values()),
        },
        "agent_config": config_to_dict(agent_config),
        "checkpoint": None if config.agent.checkpoint is None else str(config.agent.checkpoint),
        "checkpoint_sha256": manifest["checkpoint_sha256"],
        **_weights_in_use(local_worker.agent),
        **_split_identity(config.source, tokens),
        "package_version": navsim_lite.__version__,
    }
    results.atomic_write_json(out / results.SUMMARY_FILE, summary)
    return summary


class _Progress:
    """A rich progress bar with tokens/s and the running mean PDMS of the finished tokens."""

    def __init__(self, total: int, enabled: bool, label: str):
        self.total, self.enabled, self.label = total, enabled, label
        self.score_sum, self.valid, self.failed = 0.0, 0, 0
        self._progress = None

    def __enter__(self):
        if self.enabled:
            from navsim_lite.progress import counting_progress

            self._progress = counting_progress(
                "{task.fields[rate]}",
                "PDMS {task.fields[pdms]}",
                "failed {task.fields[failed]}",
                description_style="bold",  # an agent name
            )
            self._progress.__enter__()
            self._task = self._progress.add_task(self.label, total=self.total, rate="-", pdms="-", failed=0)
        return self

    def __exit__(self, *exc):
        if self._progress is not None:
            self._progress.__exit__(*exc)

    def advance(self, rows: Sequence[dict[str, Any]]) -> None:
        for row in rows:
            if row.get("valid") and row.get("score") is not None:
                self.score_sum += float(row["score"])
                self.valid += 1
            elif not row.get("valid"):
                self.failed += 1
        if self._progress is None:
            return
        self._progress.advance(self._task, len(rows))
        task = self._progress.tasks[0]
        speed = task.finished_speed or task.speed
        self._progress.update(
            self._task,
            rate=f"{speed:.1f} tok/s" if speed else "-",
            pdms=f"{self.score_sum / self.valid:.3f}" if self.valid else "-",
            failed=self.failed,
        )
