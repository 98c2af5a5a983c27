"""CMA-ES (pycma) as an ask/tell learner over flat parameter vectors.

pycma does the algorithm; this class adds what the project needs around it:

- maximisation and the censoring policy for stopped evaluations (``evolvers.base``): pycma
  is told *ranks*, which is all its default recombination uses, so both policies are exact;
- randomness from a private numpy ``Generator`` through pycma's ``randn`` option (pycma then
  never touches numpy's global state);
- the best *eligible* solution seen (an evaluation GESP cut short is never the best);
- restarts from the current mean when pycma's own termination criteria fire, so a fixed budget
  of simulated steps is always spent.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Sequence
from typing import Any

import cma
import numpy as np

from gesp_evo.evolvers.base import (
    BestSoFar,
    Censoring,
    VectorBest,
    check_censoring,
    check_tell,
    ranks,
    same_vector,
)
from gesp_evo.evolvers.checkpoint import dump_es, load_es
from gesp_evo.stopping.base import sign

log = logging.getLogger(__name__)


class GeneratorRandn:
    """pycma's ``randn(lam, N)`` drawn from a numpy Generator (picklable, unlike a lambda)."""

    def __init__(self, rng: np.random.Generator) -> None:
        self.rng = rng

    def __call__(self, *shape: int) -> np.ndarray:
        return self.rng.standard_normal(shape)


def pycma_options(rng: np.random.Generator) -> dict[str, Any]:
    """pycma options every learner here shares: samples from ``rng`` (pycma then never touches
    numpy's global RNG), silent, no iteration caps, and no stops on fitness values. Our learners
    tell pycma ranks (or values that drift with a novelty weight), so its value-based stops would
    see a flat best value and fire every ~10 generations; only the distribution-based stops
    (tolx, condition number, ...) may end a phase."""
    return {
        "randn": GeneratorRandn(rng),
        "seed": math.nan,
        "verbose": -9,
        "verb_log": 0,
        "verb_disp": 0,
        "maxiter": math.inf,
        "maxfevals": math.inf,
        "tolfun": 0,
        "tolfunhist": 0,
        "tolfunrel": 0,
        "tolflatfitness": math.inf,
        "tolstagnation": 0,  # 0 disables it
    }


class CMAES(VectorBest):
    """CMA-ES learner.

    Args:
        n_params: dimension of the search space.
        rng: the learner's own Generator (spawned from the run's SeedSequence).
        sigma0: initial step size.
        popsize: lambda (pycma's default ``4 + 3 ln n`` when None).
        x0: initial mean (zeros when None).
        censoring: ``value_at_stop`` or ``rank_below_completed``.
        direction: ``maximize`` or ``minimize``.

    Raises:
        LearnerError: an unknown censoring policy (at construction), or ``tell`` without a
            pending ``ask`` or given other than the batch it returned.
    """

    def __init__(
        self,
        n_params: int,
        rng: np.random.Generator,
        *,
        sigma0: float = 0.5,
        popsize: int | None = None,
        x0: Sequence[float] | None = None,
        censoring: Censoring = "value_at_stop",
        direction: str = "maximize",
    ) -> None:
        if n_params < 1:
            raise ValueError(f"n_params must be >= 1, got {n_params}")
        if not sigma0 > 0:
            raise ValueError(f"sigma0 must be > 0, got {sigma0}")
        self.n_params = int(n_params)
        self.rng = rng
        self.sigma0 = float(sigma0)
        self.popsize = popsize
        self.censoring = check_censoring(censoring)
        self.sign = sign(direction)
        start = np.zeros(n_params) if x0 is None else np.asarray(x0, dtype=float)
        self._es = self._new_es(start)
        self.generation = 0
        self.restarts = 0
        self._best = BestSoFar(self.sign, keep=lambda x: np.array(x, dtype=float))
        self._pending: list[np.ndarray] | None = None

    def _new_es(self, x0: np.ndarray) -> cma.CMAEvolutionStrategy:
        opts = pycma_options(self.rng)
        if self.popsize is not None:
            opts["popsize"] = int(self.popsize)
        return cma.CMAEvolutionStrategy(list(map(float, x0)), self.sigma0, opts)

    @property
    def done(self) -> bool:
        """CMA-ES never finishes by itself: it restarts; the run's budget ends it."""
        return False

    def ask(self) -> list[np.ndarray]:
        """The next generation of parameter vectors. Idempotent until ``tell``: asking twice
        returns the same pending batch (copies), so a checkpoint or a retry between the two
        calls cannot draw a second batch."""
        if self._pending is None:
            self._pending = [np.asarray(x, dtype=float) for x in self._es.ask()]
        return [x.copy() for x in self._pending]

    def tell(self, candidates: Sequence[np.ndarray], evaluations: Sequence[Any]) -> None:
        """Rank the generation (censoring policy applied) and update the distribution."""
        check_tell("cmaes", self._pending, candidates, evaluations, same_vector)
        assert self._pending is not None  # check_tell raised otherwise
        for x, ev in zip(candidates, evaluations, strict=True):
            self._best.consider(x, ev)
        r = ranks(evaluations, self.censoring, self.sign)
        self._es.tell(list(self._pending), r)
        self._pending = None
        self.generation += 1
        if self._es.stop():
            log.info("CMA-ES restart after %d generations: %s", self.generation, self._es.stop())
            self.restarts += 1
            self._es = self._new_es(np.asarray(self._es.mean))

    def state_dict(self) -> dict[str, Any]:
        """Everything needed to continue identically (pycma's state pickled, base64,
        and loaded back through an allow-list: ``gesp_evo.evolvers.checkpoint``)."""
        return {
            "es": dump_es(self._es),
            "rng": self.rng.bit_generator.state,
            "generation": self.generation,
            "restarts": self.restarts,
            "best_candidate": None if self.best_candidate is None else self.best_candidate.tolist(),
            "best_fitness": self.best_fitness,
        }

    def load_state_dict(self, state: dict[str, Any]) -> None:
        self._es = load_es(state["es"])
        randn = self._es.opts["randn"]
        if isinstance(randn, GeneratorRandn):
            self.rng = randn.rng
        self.rng.bit_generator.state = state["rng"]
        self.generation = int(state["generation"])
        self.restarts = int(state["restarts"])
        bc = state.get("best_candidate")
        self._best.restore(None if bc is None else np.asarray(bc, dtype=float),
                           state.get("best_fitness"))
        self._pending = None
