"""Tiny nested runs under each body stopper, and each rule recomputed independently over stored
learning curves: shared by the body-stopper, report and shadow tests."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np

from gesp_evo.experiment.config import load_experiment
from gesp_evo.experiment.runner import RunSummary, run_experiment
from gesp_evo.experiment.store import Store

ROOT = Path(__file__).resolve().parents[1]
TWO_LEVEL = ROOT / "configs" / "nested" / "lsystem_gesp_two_level.yaml"


#: 3 outer generations (2 bodies, then 4 and 4), 6 inner evaluations of at most 300 steps
TINY: dict[str, Any] = {
    "learner.mu": 2, "learner.lambda": 4, "nested.learner.popsize": 3,
    "nested.budget": {"evaluations": 6}, "task.t_max": 300, "stopper.t_grace": 30,
    "budget.generations": 3, "budget.steps": 10_000_000, "reevaluate.final_episodes": 0,
}


#: each new body stopper, with parameters that halt some bodies and not others at TINY
STOPPERS: dict[str, dict[str, Any]] = {
    "no_gain": {"type": "no_gain"},
    "percentile": {"type": "percentile", "q": 25, "startup": 2},
    "median": {"type": "median", "startup": 1},
    "rungs": {"type": "rungs", "eta": 2},
}


def run(tmp_path: Path, name: str, raw_from: dict[str, Any] | None = None,
        **over: Any) -> tuple[Path, RunSummary]:
    cfg, raw = load_experiment(TWO_LEVEL, {**TINY, **over})
    s = run_experiment(cfg, raw_from if raw_from is not None else raw, tmp_path / name,
                       progress=False)
    return tmp_path / name / "run.db", s


def bodies_of(db: Path) -> list[dict[str, Any]]:
    s = Store.open(db)
    try:
        return s.bodies()
    finally:
        s.close()


# -- independent recomputations of each rule over the stored learning curves -----------------
def _no_gain(curve: np.ndarray, peers: list[np.ndarray], ratio: float = 0.5,
             grace: int = 0) -> int | None:
    for t in range(1, len(curve) + 1):
        s = round(ratio * t)
        if t > grace and 1 <= s < t and curve[t - 1] <= curve[s - 1]:
            return t
    return None


def _percentile(q: float, startup: int, warmup: int = 0, interval: int = 1):
    def decide(curve: np.ndarray, peers: list[np.ndarray]) -> int | None:
        if len(peers) < startup:
            return None
        t = warmup + interval
        while t <= len(curve):
            at = [p[t - 1] for p in peers if len(p) >= t]
            if not at:
                return None
            if curve[t - 1] < np.percentile(at, q):
                return t
            t += interval
        return None
    return decide


def _rungs(min_resource: int = 1, eta: int = 3, startup: int = 0):
    def decide(curve: np.ndarray, peers: list[np.ndarray]) -> int | None:
        if len(peers) < startup:
            return None
        k = 0
        while (t := min_resource * eta ** k) <= len(curve):
            at = sorted((p[t - 1] for p in peers if len(p) >= t), reverse=True)
            if not at:
                return None
            if curve[t - 1] < at[max((len(at) + 1) // eta, 1) - 1]:
                return t
            k += 1
        return None
    return decide


RULES = {"no_gain": _no_gain, "percentile": _percentile(25, 2), "median": _percentile(50, 1),
         "rungs": _rungs(eta=2)}
