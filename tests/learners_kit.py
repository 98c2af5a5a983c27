"""A kit for the learners' tests: a one-number genome, a hand-made evaluation, one generation."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

from gesp_evo.evaluation import Evaluation


@dataclass(frozen=True)
class Toy:
    """A one-number genome: its fitness is its value; mutation adds ``step``."""

    kind = "toy"
    value: float
    step: float = -1.0

    @classmethod
    def random(cls, rng: np.random.Generator) -> Toy:
        return cls(float(rng.integers(0, 100)))

    def mutate(self, rng: np.random.Generator) -> Toy:
        return Toy(self.value + self.step, self.step)

    def to_dict(self) -> dict[str, Any]:
        return {"kind": "toy", "value": self.value, "step": self.step}

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> Toy:
        return cls(d["value"], d["step"])


def ev(f: float, outcome: str = "completed", eligible: bool = True) -> Evaluation:
    return Evaluation(fitness=f, steps=10, outcome=outcome, eligible=eligible)


def tell_all(learner: Any, fitness: Any) -> list[Any]:
    """One generation: ask, score every candidate with ``fitness``, tell; the batch."""
    batch = learner.ask()
    learner.tell(batch, [fitness(g) for g in batch])
    return batch
