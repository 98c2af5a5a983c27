"""Executors: run a batch of evaluation tasks and return results in submission order.

``map(tasks)`` returns the results in submission order; ``completed(tasks)`` yields
``(index, result)`` as each task finishes (the nested runner keeps every finished body at once).

Results never depend on the executor or the number of workers: every task carries its own seed
and a frozen stopper, and the main process applies ``stopper.end`` in submission order.

A worker process that dies under a task (SIGKILL, a segfault in a simulator, the OOM killer)
does not end the run. The process pool is rebuilt and every task that had not finished is run
again, one at a time, so that a second death names its task unambiguously: that task, having
now been tried twice, is recorded as ``failed`` with the error saying so; the others, run
again from the same seeds, give exactly the records they would have given. Ray retries a task
whose worker died once (``max_retries=1``) and the same failed record follows a second death.
"""

from __future__ import annotations

import logging
import multiprocessing as mp
import os
import threading
from collections.abc import Iterator, Sequence
from concurrent.futures import CancelledError, Future, ProcessPoolExecutor, as_completed
from concurrent.futures.process import BrokenProcessPool
from typing import Any, Protocol, runtime_checkable

from gesp_evo.errors import ConfigError, MissingExtraError
from gesp_evo.evaluation import Evaluation
from gesp_evo.experiment.config import ExecutorConfig
from gesp_evo.experiment.problems import EvalTask, failed_evaluation, run_task

log = logging.getLogger(__name__)

_BLAS_VARS = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS",
              "NUMEXPR_NUM_THREADS", "VECLIB_MAXIMUM_THREADS")


@runtime_checkable
class Executor(Protocol):
    """What the runner needs from an executor: results in submission order (``map``), as each
    finishes (``completed``), or one task at a time as a future (``submit``, speculative runs)."""

    workers: int

    def map(self, tasks: Sequence[Any]) -> list[Evaluation]: ...

    def completed(self, tasks: Sequence[Any]) -> Iterator[tuple[int, Evaluation]]: ...

    def submit(self, task: Any) -> Future: ...

    def close(self) -> None: ...


class SerialExecutor:
    """Everything in this process, one after the other."""

    workers = 1

    def map(self, tasks: Sequence[EvalTask]) -> list[Evaluation]:
        return [run_task(t) for t in tasks]

    def completed(self, tasks: Sequence[Any]) -> Iterator[tuple[int, Evaluation]]:
        for i, t in enumerate(tasks):
            yield i, run_task(t)

    def submit(self, task: Any) -> Future:
        fut: Future = Future()
        fut.set_result(run_task(task))
        return fut

    def close(self) -> None:
        pass


def _pin_blas() -> None:
    for var in _BLAS_VARS:
        os.environ[var] = "1"


def _worker_start() -> None:
    """A worker's set-up: BLAS on one thread, and its simulators freed before the interpreter
    shuts down (pymunk's callbacks cannot run during shutdown and would each print a warning)."""
    import atexit

    from gesp_evo.experiment.problems import clear_problems

    _pin_blas()
    atexit.register(clear_problems)


def _run_chunk(tasks: Sequence[Any]) -> list[Evaluation]:
    return [run_task(t) for t in tasks]


#: the error of a task whose worker died on its first run and again on its retry
WORKER_DIED = "worker process died while running this task (twice: first run and retry)"


class ProcessExecutor:
    """A local pool of ``workers`` processes (spawned, so each imports numpy with BLAS pinned
    to one thread and no state is inherited from the parent). A dead worker is replaced and
    its tasks retried (see the module docstring)."""

    def __init__(self, workers: int) -> None:
        self.workers = workers
        #: how many times a dead worker broke the pool (each time it was rebuilt)
        self.rebuilds = 0
        self._lock = threading.RLock()  # guards swapping the pool (``submit``'s retry threads)
        self._retry_lock = threading.Lock()  # one retry at a time: a death names its task
        self._pool = self._new_pool()

    def _new_pool(self) -> ProcessPoolExecutor:
        saved = {v: os.environ.get(v) for v in _BLAS_VARS}
        _pin_blas()  # spawned children read these at start-up
        try:
            return ProcessPoolExecutor(
                max_workers=self.workers, mp_context=mp.get_context("spawn"),
                initializer=_worker_start,
            )
        finally:
            for v, old in saved.items():
                if old is None:
                    os.environ.pop(v, None)
                else:
                    os.environ[v] = old

    def _rebuild(self) -> None:
        """A worker died: the pool is broken for good (``ProcessPoolExecutor``'s rule), so
        replace it."""
        with self._lock:
            log.warning("a worker process died; replacing the process pool, retrying its tasks")
            self.rebuilds += 1
            self._pool.shutdown(wait=False, cancel_futures=True)
            self._pool = self._new_pool()

    def _retry_alone(self, task: Any) -> Evaluation:
        """Run a task that was in flight when a worker died, alone in a fresh pool: a death
        now is its own (its second), and it becomes a failed evaluation."""
        with self._retry_lock:
            pool = self._pool
            try:
                return pool.submit(run_task, task).result()
            except BrokenProcessPool:
                with self._lock:
                    if self._pool is pool:
                        self._rebuild()
                return failed_evaluation(task, WORKER_DIED)

    def _completed_chunks(self, chunks: Sequence[Sequence[Any]]
                          ) -> Iterator[tuple[int, list[Evaluation]]]:
        """``(chunk index, results)`` as chunks finish, surviving dead workers."""
        try:
            futures = {self._pool.submit(_run_chunk, list(c)): k for k, c in enumerate(chunks)}
        except BrokenProcessPool:  # broken by a death nobody collected yet
            self._rebuild()
            futures = {self._pool.submit(_run_chunk, list(c)): k for k, c in enumerate(chunks)}
        unfinished: list[int] = []
        seen: set[int] = set()
        for fut in as_completed(futures):
            try:
                res = fut.result()
            except (BrokenProcessPool, CancelledError):
                break
            seen.add(futures[fut])
            yield futures[fut], res
        # chunks that finished before the break keep their results; the rest run again
        for f, k in futures.items():
            if k in seen:
                continue
            if f.done() and not f.cancelled() and f.exception() is None:
                yield k, f.result()
            else:
                unfinished.append(k)
        if not unfinished:
            return
        self._rebuild()
        for k in sorted(unfinished):
            yield k, [self._retry_alone(t) for t in chunks[k]]

    def map(self, tasks: Sequence[EvalTask]) -> list[Evaluation]:
        size = max(1, len(tasks) // (4 * self.workers))
        chunks = [tasks[i:i + size] for i in range(0, len(tasks), size)]
        out: list[list[Evaluation] | None] = [None] * len(chunks)
        for k, res in self._completed_chunks(chunks):
            out[k] = res
        return [ev for res in out for ev in res or []]

    def submit(self, task: Any) -> Future:
        """A future for one task; a dead worker is survived as in ``map`` (the task retried
        once in a fresh pool, then failed)."""
        outer: Future = Future()
        outer.set_running_or_notify_cancel()

        def first_done(fut: Future) -> None:
            exc = None if fut.cancelled() else fut.exception()
            if exc is None and not fut.cancelled():
                outer.set_result(fut.result())
            elif fut.cancelled() or isinstance(exc, BrokenProcessPool):
                # not from the dying pool's own thread, which its shutdown joins
                threading.Thread(target=retry, daemon=True).start()
            else:
                outer.set_exception(exc)

        def retry() -> None:
            try:
                with self._lock:
                    if self._pool is pool:
                        self._rebuild()
                outer.set_result(self._retry_alone(task))
            except BaseException as exc:  # pragma: no cover - handed to the caller
                outer.set_exception(exc)

        with self._lock:
            pool = self._pool
            try:
                inner = pool.submit(run_task, task)
            except BrokenProcessPool:
                self._rebuild()
                pool = self._pool
                inner = pool.submit(run_task, task)
        inner.add_done_callback(first_done)
        return outer

    def completed(self, tasks: Sequence[Any]) -> Iterator[tuple[int, Evaluation]]:
        for k, res in self._completed_chunks([[t] for t in tasks]):
            yield k, res[0]

    def close(self) -> None:
        self._pool.shutdown(wait=True, cancel_futures=True)


class RayExecutor:
    """Tasks on a Ray cluster (``address="auto"`` joins an existing one; None starts a local one)."""

    def __init__(self, workers: int, address: str | None) -> None:
        try:
            import ray
        except ImportError:
            raise MissingExtraError(
                "executor.type=ray needs the ray extra: pip install 'gesp-evo[ray]'"
            ) from None
        self._ray = ray
        if not ray.is_initialized():
            # no address: always a fresh local instance ("local"), never a cluster that happens
            # to run on this machine (ray.init() alone joins one, and then refuses num_cpus)
            kwargs: dict[str, Any] = ({"address": address} if address
                                      else {"address": "local", "num_cpus": workers})
            ray.init(log_to_driver=False, **kwargs)
        self._remote = ray.remote(max_retries=1)(run_task)  # a dead worker: one retry
        self._died = tuple(getattr(ray.exceptions, n) for n in
                           ("WorkerCrashedError", "OutOfMemoryError", "NodeDiedError")
                           if hasattr(ray.exceptions, n))
        self.workers = workers

    def _get(self, ref: Any, task: Any) -> Evaluation:
        try:
            return self._ray.get(ref)
        except self._died:  # its worker died on the first run and on the retry
            return failed_evaluation(task, WORKER_DIED)

    def map(self, tasks: Sequence[EvalTask]) -> list[Evaluation]:
        refs = [self._remote.remote(t) for t in tasks]
        return [self._get(r, t) for r, t in zip(refs, tasks, strict=True)]

    def submit(self, task: Any) -> Future:
        inner = self._remote.remote(task).future()
        outer: Future = Future()
        outer.set_running_or_notify_cancel()

        def done(fut: Future) -> None:
            exc = fut.exception()
            if exc is None:
                outer.set_result(fut.result())
            elif isinstance(exc, self._died):
                outer.set_result(failed_evaluation(task, WORKER_DIED))
            else:
                outer.set_exception(exc)

        inner.add_done_callback(done)
        return outer

    def completed(self, tasks: Sequence[Any]) -> Iterator[tuple[int, Evaluation]]:
        refs = {self._remote.remote(t): i for i, t in enumerate(tasks)}
        waiting = list(refs)
        while waiting:
            ready, waiting = self._ray.wait(waiting, num_returns=1)
            for r in ready:
                yield refs[r], self._get(r, tasks[refs[r]])

    def close(self) -> None:
        pass


def executor_from_config(cfg: ExecutorConfig) -> Executor:
    """The executor a config's ``executor:`` section names."""
    return make_executor(cfg.type, cfg.workers, cfg.address)


def make_executor(kind: str, workers: int = 1, address: str | None = None) -> Executor:
    """The executor named in the config."""
    if kind == "serial" or (kind == "process" and workers == 1):
        return SerialExecutor()
    if kind == "process":
        return ProcessExecutor(workers)
    if kind == "ray":
        return RayExecutor(workers, address)
    raise ConfigError(f"executor.type: unknown executor {kind!r}")
