"""A kit for the stoppers' tests: feed a hand-made curve, end an evaluation with one."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass
class Rec:
    fitness: float
    steps: int
    outcome: str = "completed"
    eligible: bool = True
    curve: np.ndarray | None = None


def stop_step(stopper, curve) -> int | None:
    """Feed a curve; return the 1-based step at which the stopper fires (None: never)."""
    stopper.begin()
    for t, f in enumerate(curve, start=1):
        if stopper.report(t, float(f)):
            return t
    return None


def complete(stopper, curve, outcome="completed", eligible=True):
    curve = np.asarray(curve, dtype=float)
    stopper.end(Rec(float(curve[-1]), len(curve), outcome, eligible, curve))
