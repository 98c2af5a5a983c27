"""Executors: run a batch of evaluation tasks and return results in submission order.

``map(tasks)`` returns the results in submission order; ``completed(tasks)`` yields
``(index, result)`` as each task finishes (the nested runner keeps every finished body at once).

Results never depend on the executor or the number of workers: every task carries its own seed
and a frozen stopper, and the main process applies ``stopper.end`` in submission order.
"""

from __future__ import annotations

import logging
import multiprocessing as mp
import os
from collections.abc import Iterator, Sequence
from concurrent.futures import Future, ProcessPoolExecutor, as_completed
from typing import Any

from gesp_evo.evaluation import Evaluation
from gesp_evo.experiment.errors import UserError
from gesp_evo.experiment.problems import EvalTask, run_task

log = logging.getLogger(__name__)

_BLAS_VARS = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS",
              "NUMEXPR_NUM_THREADS", "VECLIB_MAXIMUM_THREADS")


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


class ProcessExecutor:
    """A local pool of ``workers`` processes (spawned, so each imports numpy with BLAS pinned
    to one thread and no state is inherited from the parent)."""

    def __init__(self, workers: int) -> None:
        self.workers = workers
        saved = {v: os.environ.get(v) for v in _BLAS_VARS}
        _pin_blas()  # spawned children read these at start-up
        try:
            self._pool = ProcessPoolExecutor(
                max_workers=workers, mp_context=mp.get_context("spawn"), initializer=_worker_start
            )
        finally:
            for v, old in saved.items():
                if old is None:
                    os.environ.pop(v, None)
                else:
                    os.environ[v] = old

    def map(self, tasks: Sequence[EvalTask]) -> list[Evaluation]:
        chunk = max(1, len(tasks) // (4 * self.workers))
        return list(self._pool.map(run_task, tasks, chunksize=chunk))

    def submit(self, task: Any) -> Future:
        return self._pool.submit(run_task, task)

    def completed(self, tasks: Sequence[Any]) -> Iterator[tuple[int, Evaluation]]:
        futures = {self._pool.submit(run_task, t): i for i, t in enumerate(tasks)}
        for fut in as_completed(futures):
            yield futures[fut], fut.result()

    def close(self) -> None:
        self._pool.shutdown(wait=True, cancel_futures=True)


class RayExecutor:
    """Tasks on a Ray cluster (``address="auto"`` joins an existing one; None starts a local one)."""

    def __init__(self, workers: int, address: str | None) -> None:
        try:
            import ray
        except ImportError:
            raise UserError(
                "executor.type=ray needs the ray extra: pip install 'gesp-evo[ray]'"
            ) from None
        self._ray = ray
        if not ray.is_initialized():
            kwargs: dict[str, Any] = {"address": address} if address else {"num_cpus": workers}
            ray.init(log_to_driver=False, **kwargs)
        self._remote = ray.remote(run_task)
        self.workers = workers

    def map(self, tasks: Sequence[EvalTask]) -> list[Evaluation]:
        return list(self._ray.get([self._remote.remote(t) for t in tasks]))

    def submit(self, task: Any) -> Future:
        return self._remote.remote(task).future()

    def completed(self, tasks: Sequence[Any]) -> Iterator[tuple[int, Evaluation]]:
        refs = {self._remote.remote(t): i for i, t in enumerate(tasks)}
        waiting = list(refs)
        while waiting:
            ready, waiting = self._ray.wait(waiting, num_returns=1)
            for r in ready:
                yield refs[r], self._ray.get(r)

    def close(self) -> None:
        pass


def make_executor(kind: str, workers: int = 1, address: str | None = None) -> Any:
    """The executor named in the config."""
    if kind == "serial" or (kind == "process" and workers == 1):
        return SerialExecutor()
    if kind == "process":
        return ProcessExecutor(workers)
    if kind == "ray":
        return RayExecutor(workers, address)
    raise UserError(f"executor.type: unknown executor {kind!r}")
