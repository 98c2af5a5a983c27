"""The OpenAI evolution strategy (Salimans et al., 2017) as an ask/tell learner.

Each generation samples ``popsize / 2`` antithetic pairs ``mean +- sigma * eps``, ranks the
fitnesses (centred ranks in [-0.5, 0.5], so the scale of the objective does not matter) and
moves the mean along the ranked sum of the perturbations. A stopped evaluation counts with its
partial fitness, a failed one as the worst. Its only randomness is the run's generator.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Annotated, Any

import numpy as np
from pydantic import Field


class OpenAIES:
    """OpenAI-ES: antithetic Gaussian sampling, centred ranks, plain gradient steps.

    Args:
        popsize: candidates per generation (even: antithetic pairs).
        sigma: the perturbations' standard deviation.
        learning_rate: the step along the estimated gradient.
    """

    def __init__(self, n_params: int, rng: np.random.Generator, *,
                 popsize: Annotated[int, Field(gt=1, multiple_of=2)] = 8,
                 sigma: Annotated[float, Field(gt=0)] = 0.1,
                 learning_rate: Annotated[float, Field(gt=0)] = 0.05,
                 x0: Any = None, direction: str = "maximize") -> None:
        self.n, self.rng = n_params, rng
        self.popsize, self.sigma, self.learning_rate = popsize, sigma, learning_rate
        self.sign = 1.0 if direction == "maximize" else -1.0
        self.mean = np.zeros(n_params) if x0 is None else np.asarray(x0, dtype=float)
        self._eps: np.ndarray | None = None
        self._best: tuple[np.ndarray, float] | None = None

    done = False

    @property
    def best(self) -> tuple[np.ndarray, float] | None:
        return self._best

    def ask(self) -> list[np.ndarray]:
        if self._eps is None:
            half = self.rng.standard_normal((self.popsize // 2, self.n))
            self._eps = np.concatenate([half, -half])
        return [self.mean + self.sigma * e for e in self._eps]

    def tell(self, candidates: Sequence[Any], evaluations: Sequence[Any]) -> None:
        assert self._eps is not None and len(evaluations) == len(self._eps)
        scores = np.array([self.sign * ev.fitness if ev.outcome != "failed" else -np.inf
                           for ev in evaluations])
        ranks = np.empty(len(scores))
        ranks[np.argsort(scores, kind="stable")] = np.arange(len(scores))
        weights = ranks / (len(scores) - 1) - 0.5
        grad = weights @ self._eps / (len(scores) * self.sigma)
        for x, ev in zip(candidates, evaluations, strict=True):
            if ev.eligible and ev.outcome != "failed" and (
                    self._best is None or self.sign * ev.fitness > self.sign * self._best[1]):
                self._best = (np.asarray(x, dtype=float), float(ev.fitness))
        self.mean = self.mean + self.learning_rate * grad
        self._eps = None

    def state_dict(self) -> dict[str, Any]:
        best = None if self._best is None else [self._best[0].tolist(), self._best[1]]
        return {"mean": self.mean.tolist(), "rng": self.rng.bit_generator.state, "best": best,
                "eps": None if self._eps is None else self._eps.tolist()}

    def load_state_dict(self, state: dict[str, Any]) -> None:
        self.mean = np.asarray(state["mean"], dtype=float)
        self.rng.bit_generator.state = state["rng"]
        best = state["best"]
        self._best = None if best is None else (np.asarray(best[0], dtype=float), best[1])
        self._eps = None if state["eps"] is None else np.asarray(state["eps"], dtype=float)
