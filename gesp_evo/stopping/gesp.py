"""GESP: Generalized Early Stopping for direct Policy search (Arza, Le Goff, Hart).

GESP keeps the curve ``ref[t]`` of the best solution evaluated *to the end* so far and stops a
new evaluation at step ``t > t_grace`` when it falls clearly behind that curve:

- ``rule="paper"`` (the paper's Equation 1)::

      max(f[t], f[t - g]) < min(ref[t], ref[t - g])

  A re-evaluation of the reference itself is never stopped by this rule, whatever the curve's
  shape, because ``max(a, b) >= min(a, b)``.
- ``rule="simple"`` (the default): ``f[t] < ref[t - g]``, the test the original experiment
  code ran. The two rules agree whenever both curves are monotone non-decreasing; on
  non-monotone curves (a 2D creature's x position) the simple rule stops more.

The defaults (``DEFAULT_RULE``, ``DEFAULT_GRACE_FRACTION``) are what the evidence supports, not
what the paper states: docs/stopping.md, "Defaults", says why (its figures are on the
benchmarks page). A replication of the
paper names ``rule="paper"``.

Modification 1 (always on unless ``require_eligible=False``): an evaluation cut short by GESP
is never eligible as the best and never becomes the reference; only an eligible evaluation
(completed, ended by the task, or cut short by a problem-specific stopper) with a *strictly*
better final value replaces it. A reference that ended before ``t_max`` is held at its last value.

Modification 2 (optional, ``k > 0``): compare ``f[t] + k*t`` instead of ``f[t]`` (in the direction
of improvement), which makes a monotone decreasing objective such as Pendulum's increasing. Only
the stopping decisions use it; recorded fitness values stay the raw objective.

Minimisation is handled by negating ``f`` internally, so everything above reads the same.
"""

from __future__ import annotations

import copy
import math
from collections.abc import Mapping
from typing import Any, Literal

from gesp_evo.errors import StopperError
from gesp_evo.stopping.base import FAILED, Direction, FinishedEvaluation, Stopper

Rule = Literal["paper", "simple"]
#: the rule GESP uses when none is named: in the 2D world it saved more than the paper's rule,
#: neither losing any of the best body (docs/stopping.md, Defaults)
DEFAULT_RULE: Rule = "simple"
#: the grace period when neither t_grace nor grace_fraction is given: the paper's recommendation
#: for a task it has not tuned, 0.2 t_max (its t_grace sweep), and the arena's setting at scale
DEFAULT_GRACE_FRACTION = 0.2


def resolve_grace(t_max: int, t_grace: int | None, grace_fraction: float | None) -> int:
    """Turn ``t_grace`` (steps) or ``grace_fraction`` (of ``t_max``) into a step count; neither
    given: ``DEFAULT_GRACE_FRACTION`` of ``t_max``.

    Raises StopperError if both are given or unless ``0 <= t_grace < t_max``.
    """
    if isinstance(t_max, bool) or not isinstance(t_max, int) or t_max < 1:
        raise StopperError(f"t_max must be a positive integer, got {t_max!r}")
    if t_grace is not None and grace_fraction is not None:
        raise StopperError("give at most one of t_grace (steps) and grace_fraction (of t_max)")
    if t_grace is None and grace_fraction is None:
        grace_fraction = DEFAULT_GRACE_FRACTION
    if grace_fraction is not None:
        if not (0.0 <= float(grace_fraction) < 1.0):
            raise StopperError(f"grace_fraction must be in [0, 1), got {grace_fraction!r}")
        t_grace = int(round(float(grace_fraction) * t_max))
    if isinstance(t_grace, bool) or not isinstance(t_grace, int):
        raise StopperError(f"t_grace must be an integer number of steps, got {t_grace!r}")
    if not (0 <= t_grace < t_max):
        raise StopperError(f"t_grace must satisfy 0 <= t_grace < t_max={t_max}, got {t_grace}")
    return t_grace


class GESP(Stopper):
    """The paper's generic early-stopping rule, with its reference curve.

    Args:
        t_max: the longest evaluation, in control steps (the reference has this length).
        t_grace: grace period in steps; or
        grace_fraction: grace period as a fraction of ``t_max`` (rounded to whole steps);
            neither: ``DEFAULT_GRACE_FRACTION``.
        rule: ``"simple"`` (``f[t] < ref[t-g]``, ``DEFAULT_RULE``) or ``"paper"`` (max/min form).
        direction: ``"maximize"`` or ``"minimize"``.
        k: Modification 2 slope (0 disables it).
        require_eligible: Modification 1; ``False`` reproduces the original code, where any
            evaluation with a better final value became the reference.
    """

    name = "gesp"
    eligible_when_stopped = False

    def __init__(
        self,
        t_max: int,
        t_grace: int | None = None,
        *,
        grace_fraction: float | None = None,
        rule: Rule = DEFAULT_RULE,
        direction: Direction = "maximize",
        k: float = 0.0,
        require_eligible: bool = True,
    ) -> None:
        super().__init__(direction)
        self.t_grace = resolve_grace(t_max, t_grace, grace_fraction)
        self.t_max = t_max
        if rule not in ("paper", "simple"):
            raise StopperError(f"rule must be 'paper' or 'simple', got {rule!r}")
        self.rule: Rule = rule
        if not math.isfinite(k) or k < 0:
            raise StopperError(f"k (Modification 2) must be a finite number >= 0, got {k!r}")
        self.k = float(k)
        self.require_eligible = bool(require_eligible)
        self._paper = rule == "paper"
        # Signed (and Modification-2 shifted) values, indexed by the 1-based step t.
        self._cur: list[float] = [0.0] * (t_max + 1)
        self._ref: list[float] | None = None
        self._ref_final = -math.inf  # signed raw final value of the reference
        self._frozen = False

    # -- the hot path ------------------------------------------------------------------------
    def report(self, t: int, f: float, info: Mapping[str, Any] | None = None) -> bool:
        v = self._s * f + self.k * t
        cur = self._cur
        try:
            cur[t] = v
        except IndexError:  # free on the normal path; a clear error instead of a bare one
            raise StopperError(
                f"GESP(t_max={self.t_max}) was asked about step t={t}: evaluations must not "
                "run longer than the stopper's t_max"
            ) from None
        ref = self._ref
        g = self.t_grace
        if ref is None or t <= g:
            return False
        if self._paper:
            b = cur[t - g]
            hi = v if v > b else b
            r1 = ref[t]
            r2 = ref[t - g]
            return hi < (r1 if r1 < r2 else r2)
        return v < ref[t - g]

    # -- learning between evaluations -------------------------------------------------------
    def end(self, evaluation: FinishedEvaluation) -> None:
        """Adopt ``evaluation`` as the reference if it qualifies (Modification 1)."""
        if self._frozen or evaluation.outcome == FAILED:
            return
        if self.require_eligible and not evaluation.eligible:
            return
        final = self._s * float(evaluation.fitness)
        if not math.isfinite(final) or not final > self._ref_final:
            return
        curve = evaluation.curve
        if curve is None:
            raise StopperError("GESP needs the per-step curve of each evaluation (keep curves)")
        steps = min(int(evaluation.steps), len(curve), self.t_max)
        if steps < 1:
            return
        s, k = self._s, self.k
        raw = [s * float(x) for x in curve[:steps]]
        held = raw[-1]
        ref = [0.0] * (self.t_max + 1)
        for t in range(1, self.t_max + 1):
            ref[t] = (raw[t - 1] if t <= steps else held) + k * t
        ref[0] = ref[1]
        self._ref = ref
        self._ref_final = final

    @property
    def reference(self) -> list[float] | None:
        """The reference curve f_best[1..t_max] in the objective's own sign (None before any)."""
        if self._ref is None:
            return None
        s, k = self._s, self.k
        return [(self._ref[t] - k * t) * s for t in range(1, self.t_max + 1)]

    @property
    def reference_final(self) -> float | None:
        """The reference's final objective value (None before any)."""
        return None if self._ref is None else self._s * self._ref_final

    def frozen(self) -> GESP:
        """A worker's view: it shares the reference list (``end`` replaces ``_ref`` with a new
        list and never writes into the old one, so sharing is safe) and owns a fresh scratch
        curve. No copy of the reference: freezing costs one allocation of ``t_max`` floats,
        far below the cost of even a short evaluation."""
        clone = copy.copy(self)
        clone._cur = [0.0] * (self.t_max + 1)
        clone._frozen = True
        return clone

    def state_dict(self) -> dict[str, Any]:
        return {
            "t_max": self.t_max,
            "t_grace": self.t_grace,
            "rule": self.rule,
            "direction": self.direction,
            "k": self.k,
            "reference": self.reference,
        }

    def load_state_dict(self, state: Mapping[str, Any]) -> None:
        for key in ("t_max", "t_grace", "rule", "direction", "k"):
            if key in state and state[key] != getattr(self, key):
                raise StopperError(
                    f"checkpoint has {key}={state[key]!r} but this GESP has {getattr(self, key)!r}"
                )
        reference = state.get("reference")
        self._ref = None
        self._ref_final = -math.inf
        if reference is not None:
            s, k = self._s, self.k
            ref = [0.0] + [s * float(x) + k * t for t, x in enumerate(reference, start=1)]
            ref[0] = ref[1]
            self._ref = ref
            self._ref_final = s * float(reference[-1])

    def __repr__(self) -> str:
        return (
            f"GESP(t_max={self.t_max}, t_grace={self.t_grace}, rule={self.rule!r}, "
            f"direction={self.direction!r}, k={self.k})"
        )
