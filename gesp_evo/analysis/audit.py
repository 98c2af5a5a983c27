"""The false-stop audits of a nested run, summarised: how often a body stopper halted a body
that, learning on, would have beaten the best body known when it was halted (the body audit),
or the inner stopper cut an evaluation short that, run on to ``t_max``, would have beaten the
best inner fitness of its body known then (the inner audit, ``Store.inner_audits``); and by
how much.

An audited body (``Store.audits``) is a halted body whose inner learning went on, in shadow, to
the end of its inner budget. It is a *false stop* when its finished fitness is strictly better
than ``best_known`` (the best usable body fitness the body stopper knew at the halt). Audits
with no best known yet (a halt in the run's first batch) have nothing to be compared with and
are left out of ``n``. The rate's 95 % interval is Wilson's score interval, which stays inside
[0, 1] and is sensible for the few audits a run has.

Regret: ``max(0, finished - best_known)`` in the objective's direction, per audited body; its
mean over the ``n`` audits (expected loss per audited halt) and its maximum.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from typing import Any

from gesp_evo.stopping import sign as direction_sign

#: the normal quantile of a two-sided 95 % interval
Z95 = 1.959963984540054


def wilson(k: int, n: int, z: float = Z95) -> tuple[float, float]:
    """Wilson's score interval for ``k`` successes in ``n`` trials (``(0, 1)`` when n = 0).
    Its bound is exactly 0 at ``k = 0`` and exactly 1 at ``k = n`` (where floating point would
    leave a rounding residue such as 2.8e-17)."""
    if n == 0:
        return 0.0, 1.0
    p = k / n
    denom = 1 + z * z / n
    centre = (p + z * z / (2 * n)) / denom
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / denom
    return (0.0 if k == 0 else max(0.0, centre - half)), (1.0 if k == n else min(1.0, centre + half))


#: per audited level: what its line calls the audit, an audited stop, and the best known
_WORDS = {
    "body": ("false-stop audit", "audited halted bodies", "best body known at their halt",
             "no audited body had a best body to compare with"),
    "inner": ("inner false-stop audit", "audited stopped evaluations",
              "best inner fitness known at their stop",
              "no audited evaluation had a best inner fitness to compare with"),
}


@dataclass(frozen=True)
class AuditSummary:
    """What the audits say (see the module docstring)."""

    n: int
    false_stops: int
    rate: float | None
    low: float
    high: float
    regret_mean: float | None
    regret_max: float | None
    #: ``body`` (``Store.audits``) or ``inner`` (``Store.inner_audits``)
    level: str = "body"

    def line(self) -> str:
        """One line for the run's summary."""
        name, stops, known, none = _WORDS[self.level]
        if self.n == 0:
            return f"{name}: {none}"
        return (f"{name}: {self.false_stops}/{self.n} {stops} beat the {known} (rate "
                f"{self.rate:.3g}, 95% Wilson interval [{self.low:.3g}, {self.high:.3g}]); "
                f"regret mean {self.regret_mean:.4g}, max {self.regret_max:.4g}")


def false_stop_rate(audits: Sequence[Mapping[str, Any]], direction: str = "maximize",
                    level: str = "body") -> AuditSummary:
    """The false-stop rate and regret of ``audits`` (rows of ``Store.audits``, or of
    ``Store.inner_audits`` with ``level="inner"``: both name ``best_known`` and the finished
    ``fitness``)."""
    if level not in _WORDS:
        raise ValueError(f"level must be one of {sorted(_WORDS)}, got {level!r}")
    sign = direction_sign(direction)
    regrets = []
    for a in audits:
        known = a["best_known"]
        if known is None:
            continue
        f = float(a["fitness"]) if a["fitness"] is not None else math.nan
        gain = sign * (f - float(known)) if math.isfinite(f) else 0.0
        regrets.append(max(0.0, gain))
    n = len(regrets)
    k = sum(r > 0 for r in regrets)
    low, high = wilson(k, n)
    return AuditSummary(n, k, k / n if n else None, low, high,
                        sum(regrets) / n if n else None, max(regrets) if n else None, level)
