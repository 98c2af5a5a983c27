"""A body stopper that wraps any Optuna pruner over a body's learning curve.

Every finished body is one trial of an in-memory study: its learning curve (``t`` = inner
evaluation, ``f`` = best eligible inner fitness so far) its intermediate values, completed, or
pruned when a body stopper halted it. A body still learning is a running trial of a copy of
that study, rebuilt from the finished bodies when it begins: ``report`` asks the pruner about
it after each inner evaluation, and only ``end`` adds a body to what the stopper has learned,
as the stopper contract asks (a worker's frozen copy decides as the original would).
"""

from __future__ import annotations

import math
from typing import Any

import optuna
from optuna.trial import TrialState, create_trial

from gesp_evo.stopping import Stopper, StopperError

optuna.logging.set_verbosity(optuna.logging.WARNING)


class OptunaPruner(Stopper):
    """Halt a body's learning when an Optuna pruner prunes its learning curve.

    Args:
        pruner: the pruner's class in ``optuna.pruners`` (MedianPruner, PercentilePruner,
            SuccessiveHalvingPruner, HyperbandPruner, ThresholdPruner, WilcoxonPruner ...).
        options: the pruner's keyword arguments (e.g. n_startup_trials, n_warmup_steps).
    """

    name = "optuna"
    #: a body halted against its peers is not eligible as the best (as the shipped peers)
    eligible_when_stopped = False

    def __init__(self, pruner: str = "MedianPruner", options: dict[str, Any] | None = None,
                 direction: str = "maximize") -> None:
        super().__init__(direction)  # type: ignore[arg-type]
        cls = getattr(optuna.pruners, pruner, None)
        if not isinstance(cls, type) or not issubclass(cls, optuna.pruners.BasePruner):
            raise StopperError(f"pruner: {pruner!r} is not a pruner of optuna.pruners")
        self.pruner_name, self.options = pruner, dict(options or {})
        try:
            self._pruner = cls(**self.options)
        except TypeError as exc:
            raise StopperError(f"options: {exc}") from None
        #: the finished bodies: (learning curve, pruned) in the order ``end`` saw them
        self.finished: list[tuple[list[float], bool]] = []
        self._trial: Any = None

    def _study(self) -> optuna.Study:
        study = optuna.create_study(study_name="gesp-evo", direction=self.direction,
                                    pruner=self._pruner)
        for curve, pruned in self.finished:
            values = {t: v for t, v in enumerate(curve, 1) if math.isfinite(v)}
            if pruned:
                study.add_trial(create_trial(state=TrialState.PRUNED, intermediate_values=values))
            elif values:
                study.add_trial(create_trial(state=TrialState.COMPLETE,
                                             value=values[max(values)],
                                             intermediate_values=values))
        return study

    def begin(self) -> None:
        self._trial = self._study().ask()

    def report(self, t: int, f: float, info: Any = None) -> bool:
        if self._trial is None:
            raise StopperError("optuna: report before begin")
        if not math.isfinite(f):
            return False
        self._trial.report(float(f), t)
        return bool(self._trial.should_prune())

    def end(self, evaluation: Any) -> None:
        curve = [] if evaluation.curve is None else [float(v) for v in evaluation.curve]
        if evaluation.outcome != "failed":
            self.finished.append((curve, evaluation.outcome == "stopped"))
        self._trial = None

    def state_dict(self) -> dict[str, Any]:
        return {"finished": [[c, p] for c, p in self.finished]}

    def load_state_dict(self, state: Any) -> None:
        self.finished = [(list(c), bool(p)) for c, p in state["finished"]]

    def __getstate__(self) -> dict[str, Any]:
        # the running trial belongs to its study (locks inside): a copy starts without one
        return {**self.__dict__, "_trial": None}
