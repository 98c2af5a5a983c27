"""The flat level: candidates are controllers (vectors) or co-evolved genomes, each evaluated by
one rollout.

``FlatLevel`` is what the runner drives for a run without ``nested:`` (see
``gesp_evo.experiment.level``): one ``EvalTask`` per candidate, evaluated by the executor in
submission order, or, for sequential GESP on parallel workers (``executor.speculative``), by a
``Speculator`` that replays the speculative results in order. Seeds come from
``gesp_evo.experiment.seeds.eval_seed``.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any

from gesp_evo.evaluation import Evaluation
from gesp_evo.experiment import config as C
from gesp_evo.experiment import seeds
from gesp_evo.experiment.loop import gesps
from gesp_evo.experiment.problems import EvalTask, get_problem
from gesp_evo.experiment.registry import build_learner, build_stopper, construct_learner
from gesp_evo.experiment.speculative import Speculator, check_replayable
from gesp_evo.experiment.state import RunState
from gesp_evo.stopping import NeverStop, Stopper

#: evaluations dispatched and not yet replayed per worker, by default (executor.window)
SPECULATION_WINDOW = 8


class FlatLevel:
    """One level of candidates, each evaluated once (the module docstring)."""

    stopped_label = "stopped"
    bodies = False
    #: a flat run has no false-stop audit (nor an inner one)
    audit_steps = 0
    inner_audit_steps = 0

    def __init__(self, cfg: C.ExperimentConfig, custom: Stopper | None = None,
                 learner: Callable[..., Any] | None = None) -> None:
        self.cfg = cfg
        self.task = cfg.task
        self.problem = get_problem(self.task, cfg.direction)
        self.learner = (
            build_learner(cfg.learner, self.problem.n_params, seeds.learner_rng(cfg.seed),
                          cfg.direction, self.problem.genome_factory) if learner is None else
            construct_learner(learner, self.problem.n_params, seeds.learner_rng(cfg.seed),
                              cfg.direction, self.problem.genome_factory))
        self.stopper: Stopper = (custom if custom is not None else
                                 build_stopper(cfg.stopper, self.problem.t_max, cfg.direction))
        if cfg.output.shadow:  # never stop; the configured stopper is replayed offline
            self.stopper = NeverStop(cfg.direction)
        self.sync = cfg.stopper_sync
        #: the store keeps whole curves only when the config asks
        self.keep_curves = cfg.output.keep_curves
        self.speculator: Speculator | None = None
        self.speculative = False
        self.need_curves = True
        self._spec_before: dict[str, Any] = {}
        self._map: Callable[[Sequence[Any]], list[Evaluation]] | None = None

    def restore(self, state: dict[str, Any]) -> None:
        """The speculation counts of the sessions before a resume."""
        self._spec_before = state.get("speculation") or {}

    def prepare(self, generation: int) -> None:
        """Nothing to set: a flat run has no risk budget."""

    def checkpoint_extra(self) -> dict[str, Any]:
        if self.speculator is None:
            return {}
        return {"speculation": vars(self.speculator.stats).copy()}

    def attach(self, store: Any, executor: Any, on_body: Callable[[Evaluation], None]) -> None:
        """The executor the evaluations run on (the store is the runner's alone here)."""
        self.store = store
        out, ex = self.cfg.output, self.cfg.executor
        self.need_curves = bool(gesps(self.stopper)) or out.keep_curves or out.shadow
        # one worker (a serial executor) already runs the sequential order: nothing to speculate
        self.speculative = ex.speculative and executor.workers > 1
        if self.speculative:
            check_replayable(self.stopper)
            self.need_curves = True
            self.speculator = Speculator(executor.submit,
                                         ex.window or SPECULATION_WINDOW * ex.workers, ex.workers)
            stats, before = self.speculator.stats, self._spec_before
            stats.simulated_steps = int(before.get("simulated_steps", 0))
            stats.cuts = int(before.get("cuts", 0))
            stats.reruns = int(before.get("reruns", 0))
        self._map = executor.map

    def evaluate(self, tasks: Sequence[EvalTask]) -> list[Evaluation]:
        assert self._map is not None, "attach() first"
        return self._map(tasks)

    def make_task(self, cand: Any, frozen: Stopper, g: int, i: int) -> EvalTask:
        return EvalTask(self.task, self.cfg.direction, cand, frozen,
                        seeds.eval_seed(self.cfg.seed, g, i), keep_curve=self.need_curves,
                        trace=self.speculative)

    def row(self, i: int, cand: Any, ev: Evaluation, row: dict[str, Any]) -> None:
        """A flat row needs nothing beyond the runner's."""

    def stored(self, cand: Any, ev: Evaluation) -> Any:
        return self.problem.to_json(cand)

    def finish(self, state: RunState) -> int:
        """After the loop: the speculation counts into the store; returns the steps simulated
        beyond the sequential run's."""
        if self.speculator is None:
            return 0
        st = self.speculator.stats
        speculative_steps = st.simulated_steps - state.steps
        self.store.set_meta(speculation={"simulated_steps": st.simulated_steps, "cuts": st.cuts,
                                         "reruns": st.reruns,
                                         "speculative_steps": speculative_steps})
        return speculative_steps
