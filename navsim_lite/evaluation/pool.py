"""Worker processes that run chunks under supervision: a worker that dies (``os._exit``, a segfault, the
OOM killer) or overruns its chunk's deadline costs that chunk, not the run.

Each worker is a spawned process holding one built `ChunkWorker`, fed one chunk at a time over its own
pipe. The parent waits on every worker's pipe and process sentinel at once: a result is passed on; a dead
worker's chunk becomes failed rows ("worker died: exit code -11") and a fresh worker takes its place; a
worker past its chunk's deadline is killed and its chunk failed the same way ("timed out ..."). Workers
ignore Ctrl-C (the parent handles it and stops them) and exit by themselves when the parent dies, so a
killed run leaves no orphans behind.
"""

from __future__ import annotations

import contextlib
import multiprocessing
import os
import signal
import threading
import time
from collections import deque
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass
from multiprocessing.connection import wait
from typing import Any

from navsim_lite.errors import InputError

PARENT_POLL_S = 0.5  # how often a worker checks that its parent is alive
STOP_GRACE_S = 2.0  # how long a stopping worker may take to exit before it is killed


def chunk_deadline_s(token_timeout_s: float, num_tokens: int) -> float:
    """A chunk may take ``token_timeout_s`` per token: its batch is planned and scored together."""
    return token_timeout_s * num_tokens


def timed_out_reason(token_timeout_s: float, num_tokens: int) -> str:
    return (
        f"timed out after {chunk_deadline_s(token_timeout_s, num_tokens):g} s "
        f"(--token-timeout {token_timeout_s:g} s x {num_tokens} tokens of its chunk)"
    )


def died_reason(exit_code: int | None) -> str:
    return f"worker died: exit code {exit_code}"


def exit_with_parent(parent_pid: int) -> None:
    """Start a daemon thread that ends this process once ``parent_pid`` is no longer its parent."""

    def watch() -> None:
        while os.getppid() == parent_pid:
            time.sleep(PARENT_POLL_S)
        os._exit(1)

    threading.Thread(target=watch, name="exit-with-parent", daemon=True).start()


def _worker_main(connection, parent_pid: int, build: Callable[[], Any]) -> None:
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # Ctrl-C is the parent's to handle
    exit_with_parent(parent_pid)
    try:
        worker = build()
    except BaseException as error:  # the agent's initialize() may raise anything, SystemExit included
        connection.send(("failed", f"{type(error).__name__}: {error}"))
        return
    connection.send(("ready", None))
    while True:
        try:
            job = connection.recv()
        except (EOFError, OSError):  # the parent closed the pipe: it is gone or done
            return
        if job is None:
            return
        connection.send(("done", worker.run(job)))


@dataclass
class _Worker:
    process: Any
    connection: Any
    ready: bool = False
    job: Any = None
    deadline: float = 0.0


class WorkerPool:
    """``size`` supervised worker processes, each built by the picklable ``build()`` (a `ChunkWorker`
    factory); `run` yields each job's result, or ``failed(job, reason)`` for a job whose worker died or
    timed out."""

    def __init__(
        self,
        size: int,
        build: Callable[[], Any],
        token_timeout_s: float,
        failed: Callable[[Any, str], Any],
    ):
        self.size, self.build, self.token_timeout_s, self.failed = size, build, token_timeout_s, failed
        # spawn, not fork: torch and BLAS thread pools do not survive a fork reliably
        self.context = multiprocessing.get_context("spawn")
        self.workers: list[_Worker] = []

    def run(self, jobs: Sequence[Any]) -> Iterator[Any]:
        pending = deque(jobs)
        try:
            self.workers = [self._start() for _ in range(min(self.size, len(pending)))]
            while pending or any(w.job is not None for w in self.workers):
                for worker in self.workers:
                    if worker.ready and worker.job is None and pending:
                        self._dispatch(worker, pending.popleft())
                yield from self._collect()
        finally:
            self._stop_all()

    def _start(self) -> _Worker:
        parent_end, child_end = self.context.Pipe(duplex=True)
        process = self.context.Process(
            target=_worker_main, args=(child_end, os.getpid(), self.build), daemon=True
        )
        process.start()
        child_end.close()
        return _Worker(process, parent_end)

    def _dispatch(self, worker: _Worker, job) -> None:
        worker.job = job
        worker.deadline = time.monotonic() + chunk_deadline_s(self.token_timeout_s, len(job.tokens))
        worker.connection.send(job)

    def _collect(self) -> Iterator[Any]:
        """Wait for the next event (a message, a death, a deadline) and yield the results it gives."""
        busy = [w for w in self.workers if w.job is not None]
        timeout = max(0.0, min(w.deadline for w in busy) - time.monotonic()) if busy else None
        waitables = {w.connection: w for w in self.workers} | {w.process.sentinel: w for w in self.workers}
        for ready in wait(list(waitables), timeout):
            worker = waitables[ready]
            if worker not in self.workers:  # replaced earlier in this round
                continue
            if ready is worker.connection:
                yield from self._receive(worker)
            elif not worker.process.is_alive():
                yield from self._replace(worker, died_reason(worker.process.exitcode))
        now = time.monotonic()
        for worker in list(self.workers):
            if worker.job is not None and now >= worker.deadline:
                worker.process.kill()
                yield from self._replace(
                    worker, timed_out_reason(self.token_timeout_s, len(worker.job.tokens))
                )

    def _receive(self, worker: _Worker) -> Iterator[Any]:
        try:
            kind, payload = worker.connection.recv()
        except (EOFError, OSError):  # it died while its pipe still looked readable
            worker.process.join()
            yield from self._replace(worker, died_reason(worker.process.exitcode))
            return
        if kind == "failed":
            raise InputError(f"a worker could not build the agent: {payload}")
        if kind == "ready":
            worker.ready = True
            return
        worker.job = None
        yield payload

    def _replace(self, worker: _Worker, reason: str) -> Iterator[Any]:
        if not worker.ready:  # dying before its first chunk would repeat with every replacement
            raise InputError(f"a worker died while building the agent ({reason})")
        job = worker.job
        self._discard(worker)
        self.workers[self.workers.index(worker)] = self._start()
        if job is not None:
            yield self.failed(job, reason)

    def _discard(self, worker: _Worker) -> None:
        worker.process.kill()
        worker.process.join()
        worker.connection.close()

    def _stop_all(self) -> None:
        for worker in self.workers:
            with contextlib.suppress(OSError, ValueError):  # it may be gone already
                worker.connection.send(None)
        deadline = time.monotonic() + STOP_GRACE_S
        for worker in self.workers:
            worker.process.join(max(0.0, deadline - time.monotonic()))
            self._discard(worker)
        self.workers = []


def usable_cpus() -> int:
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not Linux
        return os.cpu_count() or 1
