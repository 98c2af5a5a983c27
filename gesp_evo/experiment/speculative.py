"""Sequential GESP on parallel workers: evaluate speculatively, then replay in order.

With ``stopper_sync: 1`` every evaluation must see GESP's reference as updated by all the
evaluations before it, which on its own allows one evaluation at a time. Here up to ``window``
evaluations run at once, each against the stopper as it stood when it was *dispatched*. Results
are then taken in submission order, and each is checked against the reference the sequential run
would have had at that point (all earlier evaluations ended, in order):

- the sequential rule stops it at an earlier step than it ran: the record is cut at that step
  from its own trace (curve, and the descriptor after that step where the task has one);
- it would stop it at the same step, or the evaluation ended by itself before the sequential
  rule fires: the record stands;
- the speculative run was stopped by GESP but the sequential rule lets it go further: it is
  re-run from its seed against the sequential stopper.

Only GESP learns between evaluations; a task stopper (progress rate, no movement, ...) decides on
the evaluation alone, so its decisions need no replay. The store is then identical to a serial
``stopper_sync: 1`` run for any number of workers; the budget counts the steps the sequential run
simulates, and the steps simulated beyond them are counted apart (``speculative_steps``).
"""

from __future__ import annotations

from collections.abc import Callable
from concurrent.futures import FIRST_COMPLETED, Future, wait
from dataclasses import dataclass
from typing import Any

import numpy as np

from gesp_evo.errors import ConfigError
from gesp_evo.evaluation import Evaluation
from gesp_evo.stopping import GESP, STOPPED, Stopper


def check_replayable(stopper: Stopper) -> None:
    """Speculation is exact when GESP is the only leaf that learns between evaluations."""
    for leaf in stopper.leaves():
        if not isinstance(leaf, GESP) and type(leaf).end is not Stopper.end:
            raise ConfigError(f"executor.speculative: stopper {leaf.name!r} learns between "
                              "evaluations; speculative runs support GESP and task stoppers")


def replay(ev: Evaluation, stopper: Stopper) -> Evaluation | None:
    """The record the sequential run would have written, from a speculative ``ev`` and the
    sequential ``stopper``; None when the evaluation must be re-run (it would have gone on)."""
    order = list(stopper.leaves())
    gesp_leaves = [(k, g) for k, g in enumerate(order) if isinstance(g, GESP)]
    if not gesp_leaves:
        return _clean(ev)
    curve = ev.curve
    asked = int(ev.extra.get("asked", 0))
    assert curve is not None, "speculative evaluations keep their curves"
    firsts: list[tuple[int, int, Stopper]] = []
    for k, g in gesp_leaves:
        view = g.frozen()
        view.begin()
        report = view.report
        for t in range(1, asked + 1):
            if report(t, float(curve[t - 1])):
                firsts.append((t, k, g))
                break
    if ev.outcome == STOPPED and ev.stopped_by != GESP.name:  # a task stopper fired at the end
        task_k = next((k for k, s in enumerate(order) if s.name == ev.stopped_by), len(order))
        firsts.append((ev.steps, task_k, order[min(task_k, len(order) - 1)]))
    if not firsts:
        return None if ev.outcome == STOPPED else _clean(ev)
    t, _, fired = min(firsts, key=lambda x: (x[0], x[1]))
    if not isinstance(fired, GESP) or (ev.outcome == STOPPED and ev.steps == t
                                       and ev.stopped_by == GESP.name):
        return _clean(ev)
    descriptors = ev.extra.get("descriptors")
    frac = t / ev.steps if ev.steps else 1.0
    return Evaluation(
        fitness=float(curve[t - 1]), steps=t, outcome=STOPPED, stopped_by=fired.name,
        eligible=bool(fired.eligible_when_stopped), curve=np.array(curve[:t], dtype=np.float64),
        descriptor=None if not descriptors else descriptors[t - 1],
        wall_seconds=ev.wall_seconds * frac,
    )


def _clean(ev: Evaluation) -> Evaluation:
    ev.extra = {k: v for k, v in ev.extra.items() if k not in ("asked", "descriptors")}
    return ev


@dataclass
class SpeculationStats:
    """Compute beyond the sequential run's: cut tails and re-runs."""

    simulated_steps: int = 0
    cuts: int = 0
    reruns: int = 0


class Speculator:
    """Runs one generation's evaluations speculatively on ``submit`` (an executor's) and hands
    them back in order as the sequential run has them.

    Tasks are dispatched while fewer than ``workers + 1`` are unfinished: every worker is busy
    and one more task waits in the executor's queue, so a worker that finishes takes its next
    task at once instead of waiting for this process to see its result and submit another (a
    round trip that costs a short evaluation a sizeable share of its time). No worker waits for
    an earlier, longer evaluation to be replayed either. ``window`` caps the tasks dispatched and
    not yet replayed (running or finished), which bounds how stale a dispatched stopper can be.
    """

    #: tasks kept queued beyond the running ones, so no worker idles between two tasks
    QUEUED = 1

    def __init__(self, submit: Callable[[Any], Future], window: int,
                 workers: int | None = None) -> None:
        if window < 1:
            raise ConfigError(f"executor.speculative window must be >= 1, got {window}")
        self.submit = submit
        self.window = window
        self.workers = window if workers is None else max(1, min(workers, window))
        #: unfinished tasks at most (running plus queued)
        self.in_flight = min(self.workers + self.QUEUED, window)
        self.stats = SpeculationStats()

    def run(self, n: int, make: Callable[[int, Stopper], Any], stopper: Stopper,
            on_result: Callable[[int, Evaluation], None]) -> None:
        """Evaluate tasks ``0..n-1``; ``make(i, frozen)`` builds task ``i`` with a frozen
        stopper; ``on_result(i, ev)`` is called in order with the sequential record, after
        which the caller ends ``ev`` on ``stopper`` (so the next dispatch sees it)."""
        futures: dict[int, Future] = {}
        rerun: set[int] = set()
        nxt = 0
        done = 0
        while done < n:
            unfinished = sum(1 for f in futures.values() if not f.done())
            while nxt < n and len(futures) < self.window and unfinished < self.in_flight:
                futures[nxt] = self.submit(make(nxt, stopper.frozen()))
                nxt += 1
                unfinished += 1
            head = futures[done]
            if not head.done():
                wait([f for f in futures.values() if not f.done()], return_when=FIRST_COMPLETED)
                continue
            ev = head.result()
            del futures[done]
            self.stats.simulated_steps += ev.steps
            if done in rerun:
                final: Evaluation | None = _clean(ev)
                rerun.discard(done)
            else:
                final = replay(ev, stopper)
            if final is None:  # the sequential run goes on where the speculation stopped
                self.stats.reruns += 1
                rerun.add(done)
                futures[done] = self.submit(make(done, stopper.frozen()))
                continue
            if final is not ev:
                self.stats.cuts += 1
            on_result(done, final)
            done += 1
