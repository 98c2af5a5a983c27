"""Problem-specific stoppers: rules that *define* the task, so a solution they stop stays eligible.

Each looks only at ``(t, f[t])`` (and, for task rules that need it, the step ``info``), keeps its
per-evaluation state in ``begin``/``report`` and learns nothing across evaluations.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

from gesp_evo.errors import StopperError
from gesp_evo.stopping.base import Direction, Stopper


def _finite(name: str, value: float) -> float:
    value = float(value)
    if not math.isfinite(value):
        raise StopperError(f"{name} must be a finite number, got {value!r}")
    return value


class ProgressRate(Stopper):
    """Stop when the objective falls behind a bound moving at ``rate`` per step.

    Maximising, it stops at the first ``t`` with ``f[t] < offset + rate*t``; minimising, at the
    first with ``f[t] > offset + rate*t``. The bound is accumulated step by step in float64
    (``offset + rate + rate + ...``), exactly as the 2D world's "wall of death" was, so a robot
    that stays at x = 5.0 is killed at frame 125 with ``rate=0.04`` (the sum passes 5.0 there,
    while the product ``125*0.04`` rounds to exactly 5.0). If steps are reported out of order the
    bound is recomputed as ``offset + rate*t``.
    """

    name = "progress_rate"
    eligible_when_stopped = True

    def __init__(self, rate: float, offset: float = 0.0, direction: Direction = "maximize"):
        super().__init__(direction)
        self.rate = _finite("rate", rate)
        self.offset = _finite("offset", offset)
        self.begin()

    def begin(self) -> None:
        self._t = 0
        self._bound = self.offset

    def report(self, t: int, f: float, info: Mapping[str, Any] | None = None) -> bool:
        if t == self._t + 1:
            self._bound += self.rate
        else:
            self._bound = self.offset + self.rate * t
        self._t = t
        if self._s > 0:
            return f < self._bound
        return f > self._bound

    def __repr__(self) -> str:
        return f"ProgressRate(rate={self.rate}, offset={self.offset}, direction={self.direction!r})"


class NoProgress(Stopper):
    """Stop when the best-so-far objective has not improved by more than ``min_delta`` for
    ``window`` consecutive steps (stops at ``t = t_best + window``)."""

    name = "no_progress"
    eligible_when_stopped = True

    def __init__(self, window: int, min_delta: float = 0.0, direction: Direction = "maximize"):
        super().__init__(direction)
        if isinstance(window, bool) or not isinstance(window, int) or window < 1:
            raise StopperError(f"window must be a positive integer, got {window!r}")
        self.window = window
        self.min_delta = _finite("min_delta", min_delta)
        if self.min_delta < 0:
            raise StopperError(f"min_delta must be >= 0, got {min_delta!r}")
        self.begin()

    def begin(self) -> None:
        self._best = -math.inf
        self._t_best = 0

    def report(self, t: int, f: float, info: Mapping[str, Any] | None = None) -> bool:
        v = self._s * f
        if v > self._best + self.min_delta or self._t_best == 0:
            self._best = v
            self._t_best = t
            return False
        return t - self._t_best >= self.window

    def __repr__(self) -> str:
        return (
            f"NoProgress(window={self.window}, min_delta={self.min_delta}, "
            f"direction={self.direction!r})"
        )


class Threshold(Stopper):
    """Stop at the first step ``t > after`` where the objective is worse than ``bound``
    (below it when maximising, above it when minimising)."""

    name = "threshold"
    eligible_when_stopped = True

    def __init__(self, bound: float, after: int = 0, direction: Direction = "maximize"):
        super().__init__(direction)
        self.bound = _finite("bound", bound)
        if isinstance(after, bool) or not isinstance(after, int) or after < 0:
            raise StopperError(f"after must be an integer >= 0, got {after!r}")
        self.after = after

    def report(self, t: int, f: float, info: Mapping[str, Any] | None = None) -> bool:
        if t <= self.after:
            return False
        return self._s * f < self._s * self.bound

    def __repr__(self) -> str:
        return f"Threshold(bound={self.bound}, after={self.after}, direction={self.direction!r})"
