"""Body-level pruners from the multi-fidelity literature (docs/stopping.md, "Body stoppers").

Each is an ordinary ``Stopper`` over a learning curve: ``t`` counts the resource spent so far
(inner evaluations, or simulated steps) and ``f`` is the best eligible inner fitness so far.

- ``NoGain``: stop at ``t`` when the curve has not risen since ``round(ratio * t)`` (the "continue
  training as long as there is improvement" rule). It looks only at the body's own curve.
- ``Percentile`` / ``Median``: stop when ``f(t)`` is worse than the ``q``-th percentile of the
  values at ``t`` of earlier bodies (Optuna's PercentilePruner, with ``q`` counted from the
  worse side).
- ``Rungs``: asynchronous successive halving: at rungs ``min_resource * eta**k`` a body goes on
  only if it is in the top ``1/eta`` of the earlier bodies that reached that rung (Optuna's
  SuccessiveHalvingPruner).

"Earlier bodies" are those whose ``end`` the stopper has seen: in a run, the bodies before in
submission order, frozen per chunk like GESP's reference, so decisions never depend on the
executor. ``Percentile`` and ``Rungs`` keep, per decision point, the sorted values of every
finished, non-failed body that reached it (stopped or not: a halted body did reach the points it
ran through) and, next to them, the one bound a decision needs. ``report`` reads that bound
(O(1)); ``frozen()`` shares the bounds (copy-on-write) and leaves the history behind, so a frozen
copy costs nothing to make or to send to a worker.

A report may skip values of ``t`` (e.g. ``t`` = simulated steps, reported after each inner
evaluation): a curve holds its last reported value until the next report, so a decision point
passed between two reports is judged on the earlier report's value. ``end`` reads
``evaluation.curve`` as the dense curve ``f(1..len(curve))``.
"""

from __future__ import annotations

import copy
import math
import sys
from bisect import insort
from collections.abc import Mapping, Sequence
from typing import Any

from gesp_evo.errors import StopperError
from gesp_evo.stopping.base import FAILED, Direction, FinishedEvaluation, Stopper

_NONE = -math.inf  # the bound of a decision point no earlier body reached: nothing is below it
_BEYOND = sys.maxsize  # "no decision point left" for the body being watched


def _count(name: str, value: Any, least: int) -> int:
    """An integer parameter ``>= least`` (booleans refused), or a one-line StopperError."""
    if isinstance(value, bool) or not isinstance(value, int) or value < least:
        what = "a positive integer" if least == 1 else f"an integer >= {least}"
        raise StopperError(f"{name} must be {what}, got {value!r}")
    return value


def _open_interval(name: str, value: Any, lo: float, hi: float) -> float:
    """A number strictly between ``lo`` and ``hi``, or a one-line StopperError."""
    try:
        x = float(value)
    except (TypeError, ValueError):
        x = math.nan
    if isinstance(value, bool) or not lo < x < hi:
        raise StopperError(f"{name} must be in ({lo:g}, {hi:g}), got {value!r}")
    return x


def _encode(x: float) -> float | str:
    """A float as JSON-safe data: infinities become the strings ``"inf"`` / ``"-inf"``."""
    return x if math.isfinite(x) else ("inf" if x > 0 else "-inf")


def _decode(x: float | str) -> float:
    return float(x)


def percentile_of_sorted(values: Sequence[float], q: float) -> float:
    """The ``q``-th percentile (0 < q < 100) of ascending ``values`` by linear interpolation
    between the closest ranks (numpy's default ``"linear"`` method): position
    ``p = (n - 1) * q / 100``, value ``v[lo] + (p - lo) * (v[lo + 1] - v[lo])`` with
    ``lo = floor(p)``. An infinite end wins the interpolation (``-inf`` below anything)."""
    n = len(values)
    pos = (n - 1) * (q / 100.0)
    lo = int(pos)
    frac = pos - lo
    a = values[lo]
    if frac == 0.0 or lo + 1 >= n:
        return a
    b = values[lo + 1]
    if a == b or math.isinf(a):
        return a
    if math.isinf(b):
        return b
    return a + frac * (b - a)


class NoGain(Stopper):
    """Stop at ``t > grace`` when ``f(t)`` is no better than ``f(round(ratio * t))``.

    The comparison point ``s = round(ratio * t)`` (Python's ``round``: halves go to the even
    integer) must satisfy ``1 <= s < t``; otherwise ``t`` is not judged. On a best-so-far curve
    "no better" is equality: the body has gained nothing over the last ``t - s`` steps. It looks
    only at the body's own curve and learns nothing across bodies.

    Its stops are eligible: like ``NoProgress`` it is the rule that ends the learning, not a
    prediction that the body would lose, and a run where it stops almost every body must still
    have a best.
    """

    name = "no_gain"
    eligible_when_stopped = True

    def __init__(self, ratio: float = 0.5, grace: int = 0,
                 direction: Direction = "maximize") -> None:
        super().__init__(direction)
        self.ratio = _open_interval("ratio", ratio, 0.0, 1.0)
        self.grace = _count("grace", grace, 0)
        self.begin()

    def begin(self) -> None:
        #: the signed curve so far, ``_vs[t - 1] = f(t)``; a step skipped between two reports
        #: holds the earlier report's value, steps before the first report are NaN
        self._vs: list[float] = []

    def report(self, t: int, f: float, info: Mapping[str, Any] | None = None) -> bool:
        v = self._s * f
        vs = self._vs
        gap = t - 1 - len(vs)
        if gap:
            if gap < 0:
                raise StopperError(f"no_gain was told t={t} after t={len(vs)}: t must increase")
            vs.extend([vs[-1] if vs else math.nan] * gap)  # sparse: hold the last value
        vs.append(v)
        if t <= self.grace:
            return False
        back = round(self.ratio * t)
        return 1 <= back < t and v <= vs[back - 1]

    def __repr__(self) -> str:
        return f"NoGain(ratio={self.ratio}, grace={self.grace}, direction={self.direction!r})"


class _PeerStopper(Stopper):
    """Shared machinery of ``Percentile`` and ``Rungs``: decision points ``t_i = _at(i)``
    (``i = 0, 1, ...``, strictly increasing); at each, the sorted signed values of earlier
    bodies and the bound ``_bound(values)``; a body is stopped at the first decision point
    where its signed value is strictly below the bound.

    Stops are not eligible: the rule only predicts, from other bodies, that this one would not
    have been the best (as GESP does); a halted body's controller learned less than the budget
    allows, so it is never the best nor a reference.
    """

    eligible_when_stopped = False

    def __init__(self, startup: int, direction: Direction) -> None:
        super().__init__(direction)
        self.startup = _count("startup", startup, 0)
        #: per decision point: ascending signed values of the earlier bodies that reached it
        self._values: list[list[float]] = []
        #: per decision point: the bound a body's signed value must not fall below
        self._bounds: list[float] = []
        #: per decision point: its t (``_at(i)``, kept so ``report`` needs no call)
        self._points: list[int] = []
        self._bodies = 0  # finished, non-failed bodies seen by ``end``
        self._shared = False  # the lists are shared with a frozen copy: copy before writing
        self._frozen = False
        self.begin()

    # -- what the two rules define ------------------------------------------------------------
    def _at(self, i: int) -> int:
        raise NotImplementedError

    def _bound(self, values: list[float]) -> float:
        raise NotImplementedError

    def _params(self) -> dict[str, Any]:
        raise NotImplementedError

    # -- one body -----------------------------------------------------------------------------
    def begin(self) -> None:
        bounds = self._bounds
        self._i = 0
        # the next decision point this body can be judged at (none: never stops)
        self._next = (self._points[0] if bounds and self._bodies >= self.startup else _BEYOND)
        self._prev = math.nan  # the last reported signed value (held between reports)

    def report(self, t: int, f: float, info: Mapping[str, Any] | None = None) -> bool:
        v = self._s * f
        nxt = self._next
        if t < nxt:
            self._prev = v
            return False
        bounds, points = self._bounds, self._points
        n = len(bounds)
        i = self._i
        stop = False
        while nxt <= t and not stop:
            stop = (v if nxt == t else self._prev) < bounds[i]
            i += 1
            nxt = points[i] if i < n else _BEYOND  # past the last point an earlier body reached
        self._i = i
        self._next = nxt
        self._prev = v
        return stop

    # -- learning between bodies ------------------------------------------------------------
    def end(self, evaluation: FinishedEvaluation) -> None:
        """Add the finished body's values at every decision point its curve reached."""
        if self._frozen or evaluation.outcome == FAILED:
            return
        curve = evaluation.curve
        if curve is None:
            raise StopperError(f"{self.name} needs the learning curve of each body (keep curves)")
        self._add([float(x) for x in curve])

    def _add(self, curve: Sequence[float]) -> None:
        if self._shared:
            self._bounds = list(self._bounds)
            self._points = list(self._points)
            self._shared = False
        values, bounds, s = self._values, self._bounds, self._s
        i, t, n = 0, self._at(0), len(curve)
        while t <= n:
            if i == len(values):
                values.append([])
                bounds.append(_NONE)
                self._points.append(t)
            x = s * curve[t - 1]
            if x == x:  # a NaN reached the point but has no rank: it is left out
                insort(values[i], x)
                bounds[i] = self._bound(values[i])
            i += 1
            t = self._at(i)
        self._bodies += 1

    def frozen(self) -> _PeerStopper:
        """A worker's view: the current bounds (shared; the next ``end`` copies them before
        writing) and no history, so making and pickling one costs O(decision points)."""
        clone = copy.copy(self)
        clone._values = []
        clone._frozen = True
        self._shared = True
        return clone

    @property
    def bounds(self) -> list[float]:
        """Per decision point, the bound in the objective's own sign (``-inf`` maximising /
        ``inf`` minimising where no earlier body has a value)."""
        return [self._s * b for b in self._bounds]

    @property
    def decision_points(self) -> list[int]:
        """The values of ``t`` at which some earlier body has been recorded."""
        return list(self._points)

    def state_dict(self) -> dict[str, Any]:
        if self._frozen:
            raise StopperError(f"a frozen {self.name} has no history to save")
        return {**self._params(), "direction": self.direction, "bodies": self._bodies,
                "values": [[_encode(self._s * x) for x in vals] for vals in self._values]}

    def load_state_dict(self, state: Mapping[str, Any]) -> None:
        mine = {**self._params(), "direction": self.direction}
        for key, value in mine.items():
            if key in state and state[key] != value:
                raise StopperError(
                    f"checkpoint has {key}={state[key]!r} but this {self.name} has {value!r}")
        s = self._s
        self._values = [sorted(s * _decode(x) for x in vals) for vals in state.get("values", [])]
        self._bounds = [self._bound(vals) if vals else _NONE for vals in self._values]
        self._points = [self._at(i) for i in range(len(self._values))]
        self._bodies = int(state.get("bodies", 0))
        self._shared = False


#: ``Percentile``'s q when none is given: a body in the worst quarter stops (docs/stopping.md,
#: Defaults)
DEFAULT_Q = 25.0


class Percentile(_PeerStopper):
    """Stop at a decision point ``t = warmup + j * interval`` (``j >= 1``) when ``f(t)`` is
    strictly worse than the ``q``-th percentile of the values at ``t`` of the earlier bodies
    that reached ``t``; no decision before ``startup`` bodies have finished, none at a ``t``
    no earlier body reached.

    ``q`` counts from the worse side: ``q = 25`` stops a body in the worst quarter and keeps
    the rest (Optuna's ``PercentilePruner(75)``); ``q = 50`` is the median rule. Percentiles
    interpolate linearly between ranks (``percentile_of_sorted``).
    """

    name = "percentile"

    def __init__(self, q: float = DEFAULT_Q, startup: int = 5, warmup: int = 0, interval: int = 1,
                 direction: Direction = "maximize") -> None:
        self.q = _open_interval("q", q, 0.0, 100.0)
        self.warmup = _count("warmup", warmup, 0)
        self.interval = _count("interval", interval, 1)
        super().__init__(startup, direction)

    def _at(self, i: int) -> int:
        return self.warmup + (i + 1) * self.interval

    def _bound(self, values: list[float]) -> float:
        return percentile_of_sorted(values, self.q)

    def _params(self) -> dict[str, Any]:
        return {"q": self.q, "startup": self.startup, "warmup": self.warmup,
                "interval": self.interval}

    def __repr__(self) -> str:
        return (f"Percentile(q={self.q}, startup={self.startup}, "
                f"warmup={self.warmup}, interval={self.interval}, direction={self.direction!r})")


class Median(Percentile):
    """``Percentile`` with ``q = 50`` (Optuna's MedianPruner)."""

    name = "median"

    def __init__(self, startup: int = 5, warmup: int = 0, interval: int = 1,
                 direction: Direction = "maximize") -> None:
        super().__init__(50.0, startup, warmup, interval, direction)

    def __repr__(self) -> str:
        return (f"Median(startup={self.startup}, warmup={self.warmup}, "
                f"interval={self.interval}, direction={self.direction!r})")


class Rungs(_PeerStopper):
    """Asynchronous successive halving: rungs at ``t = min_resource * eta**k`` (``k >= 0``).

    At a rung, with ``m >= 1`` earlier bodies recorded there and ``n = m + 1`` counting this
    one, the body goes on only if its value is at least the ``max(n // eta, 1)``-th best of the
    ``n`` values (ties go on); otherwise it is stopped at that rung. Equivalently: it is stopped
    when strictly worse than the ``max((m + 1) // eta, 1)``-th best earlier value. The first body
    at a rung always goes on; until ``eta`` bodies share a rung, only one at least as good as all
    earlier ones does (as in Optuna's SuccessiveHalvingPruner). No decision before ``startup``
    bodies have finished.
    """

    name = "rungs"

    def __init__(self, min_resource: int = 1, eta: int = 3, startup: int = 0,
                 direction: Direction = "maximize") -> None:
        self.min_resource = _count("min_resource", min_resource, 1)
        if isinstance(eta, bool) or not isinstance(eta, int) or eta < 2:
            raise StopperError(f"eta must be an integer >= 2, got {eta!r}")
        self.eta = eta
        super().__init__(startup, direction)

    def _at(self, i: int) -> int:
        return self.min_resource * int(self.eta ** i)

    def _bound(self, values: list[float]) -> float:
        m = len(values)
        return values[m - max((m + 1) // self.eta, 1)]

    def _params(self) -> dict[str, Any]:
        return {"min_resource": self.min_resource, "eta": self.eta, "startup": self.startup}

    def __repr__(self) -> str:
        return (f"Rungs(min_resource={self.min_resource}, eta={self.eta}, "
                f"startup={self.startup}, direction={self.direction!r})")
