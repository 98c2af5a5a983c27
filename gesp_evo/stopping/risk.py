"""The risk budget's controller: a stopper's knob moved along a ladder by its audits' false stops.

Pure and small, so a test or ``gesp-evo shadow`` replays it from a store: it takes, per audit,
the outer generation it was taken in and whether it was a false stop, and returns the ladder
index each generation ran at. docs/stopping.md ("Risk budget") states the rule; in short:

- A **ladder** is a finite list of settings of one knob, ordered from conservative (stops least)
  to aggressive (stops most), with a documented start (``LADDERS``: the stopper's default knob,
  but GESP's grace 0.5 under a budget, ``BUDGET_START_GRACE``).
- ``n_min = ceil(1 / risk)``: the fewest audits in which one false stop keeps the rate within
  the budget (20 for ``risk = 0.05``).
- A setting with ``n`` audits and ``x`` false stops is **over budget** when
  ``x > risk * max(n, n_min)``: its rate is above the budget, or, before it has ``n_min``
  audits, it already has more false stops than ``n_min`` audits may hold.
- A setting is **proven** when it has ``n >= n_min`` audits and is not over budget.
- After each outer generation, with ``(n, x)`` counted at the current setting over every audit
  so far: over budget -> the most aggressive proven setting more conservative than it, or,
  with none, the ladder's conservative end; else, with ``n >= n_min`` and a next setting that
  is not over budget by its own counts (none: not over) -> one setting more aggressive; else
  stay. Never past either end.

A setting found over budget is left and never used again (its counts no longer change), so the
walk settles: the most aggressive setting it may reach only ever comes down. Going back to a
proven setting, not one step: a start that is too aggressive for the task would otherwise
spend the budget again on every setting it passes on its way down (in the 2D world at scale
the grace passed five settings, with about two false stops at each).
"""

from __future__ import annotations

import inspect
import math
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

from gesp_evo.errors import StopperError
from gesp_evo.stopping.base import Stopper, sign
from gesp_evo.stopping.body import NoGain, Percentile, Rungs
from gesp_evo.stopping.gesp import GESP


@dataclass(frozen=True)
class Ladder:
    """One knob's settings, conservative to aggressive, the index a run starts at, and what the
    stopper runs with under the budget when its config leaves it out (``under_budget``: a
    parameter whose everyday default is not the one a budget can hold)."""

    knob: str
    settings: tuple[float, ...]
    start: int
    under_budget: Mapping[str, Any] = field(default_factory=dict)

    def setting(self, index: int) -> float:
        """The knob's value at ``index`` (an integer for an integer knob such as ``eta``)."""
        return self.settings[index]


def _from_default(stopper: type[Stopper], knob: str, settings: tuple[float, ...]) -> Ladder:
    """A ladder that starts at the stopper's own default of ``knob`` (its signature's): a risk
    budget begins where a config that names no knob stays."""
    default = inspect.signature(stopper).parameters[knob].default
    return Ladder(knob, settings, start=settings.index(default))


#: down to 0.9 t_max (under the paper's rule, one that barely stops), so a budget can be held
#: where even long graces lose solutions: in the 2D world at scale graces of 0.2 to 0.4 t_max
#: each lost about one audited solution in ten (docs/benchmarks.md, "What the grid at scale
#: says"; the simple rule's ref[t - g] does not get safer with g there, docs/stopping.md)
_GRACES = (0.9, 0.75, 0.6, 0.5, 0.4, 0.3, 0.2, 0.1, 0.05, 0.025, 0.01)
#: where GESP's walk starts under a budget when its config gives no grace: not GESP's everyday
#: default 0.2. In every setting the grid at scale ran from both starts (2D and the arena, each
#: with and without inheritance) the walk from 0.5 held a 5 % budget, the walk from 0.2 broke it
#: once: a first generation at 0.2 can spend the budget before any audit of it is in. The price
#: is the climb: where both held it, the walk from 0.5 saved more, as much, and less on the
#: shortest run (docs/benchmarks.md, "What the grid at scale says", has the figures)
BUDGET_START_GRACE = 0.5
#: Per stopper type: the knob a risk budget moves and its ladder (docs/stopping.md), each
#: starting at the stopper's default knob, GESP's at ``BUDGET_START_GRACE``.
LADDERS: dict[str, Ladder] = {
    # GESP's grace period as a fraction of t_max: a shorter grace stops sooner and more; the
    # 2D configs' fixed t_grace (130 of 4800 frames) sits between its last two settings
    # Under a budget, the paper's rule unless the config names one: the rules agree on monotone
    # curves, and on a curve that goes up and down only the paper's held a budget (the simple
    # rule's ref[t - g] moves toward the episode's start as the grace grows, not toward safety;
    # the 2D world at scale, docs/benchmarks.md "What the grid at scale says")
    "gesp": Ladder("grace_fraction", _GRACES, start=_GRACES.index(BUDGET_START_GRACE),
                   under_budget={"rule": "paper"}),
    # the percentile a body must stay above: a higher one stops more bodies
    "percentile": _from_default(Percentile, "q", (10.0, 25.0, 40.0, 50.0, 60.0, 75.0)),
    # the reduction factor: a body must be in the top 1/eta at a rung
    "rungs": _from_default(Rungs, "eta", (2, 3, 4, 6)),
    # where to look back: a ratio nearer 1 stops after a shorter stretch without gain
    "no_gain": _from_default(NoGain, "ratio", (0.3, 0.5, 0.7, 0.8, 0.9)),
}


def n_min(risk: float) -> int:
    """``ceil(1 / risk)``, the audits a setting needs before the controller moves past it (the
    tiny tolerance keeps ``1 / 0.05`` at 20 whatever its last bit)."""
    if not 0.0 < risk < 1.0:
        raise StopperError(f"risk must be in (0, 1), got {risk!r}")
    return math.ceil(1.0 / risk - 1e-9)


def over_budget(audits: int, false_stops: int, risk: float) -> bool:
    """Whether a setting with these counts is over the budget: ``x > risk * max(n, n_min)``."""
    return false_stops > risk * max(audits, n_min(risk))


def proven(audits: int, false_stops: int, risk: float) -> bool:
    """Whether a setting with these counts has shown it keeps the budget: ``n_min`` audits or
    more, and not over budget."""
    return audits >= n_min(risk) and not over_budget(audits, false_stops, risk)


def next_index(index: int, counts: Sequence[tuple[int, int]], risk: float) -> int:
    """The setting after a generation: ``counts[i]`` is ``(audits, false_stops)`` so far at
    ladder index ``i`` and ``index`` the current one (the rule in the module docstring)."""
    n, x = counts[index]
    if over_budget(n, x, risk):
        safer = [i for i in range(index) if proven(*counts[i], risk)]
        return safer[-1] if safer else 0
    if n >= n_min(risk) and index + 1 < len(counts) and not over_budget(*counts[index + 1], risk):
        return index + 1
    return index


@dataclass(frozen=True)
class Step:
    """The setting one generation ran at, and the counts at it when it was chosen."""

    generation: int
    index: int
    audits: int
    false_stops: int


def replay(ladder: Ladder, risk: float, audits: Iterable[tuple[int, bool]],
           generations: int) -> list[Step]:
    """The settings of generations ``0 .. generations - 1``: ``audits`` are ``(generation,
    false_stop)`` pairs (an audit counts at the setting of the generation it was taken in);
    generation 0 runs at ``ladder.start``, generation ``g + 1`` at ``next_index`` of generation
    ``g``'s setting with every audit of generations ``<= g`` counted."""
    by_generation: dict[int, list[bool]] = {}
    for g, false in audits:
        by_generation.setdefault(g, []).append(bool(false))
    counts = [(0, 0)] * len(ladder.settings)
    index, out = ladder.start, []
    for g in range(generations):
        out.append(Step(g, index, *counts[index]))
        flags = by_generation.get(g, [])
        n, x = counts[index]
        counts[index] = (n + len(flags), x + sum(flags))
        index = next_index(index, counts, risk)
    return out


def false_stop(fitness: Any, best_known: Any, direction: str) -> bool | None:
    """Whether an audit is a false stop: its finished fitness strictly better than the best
    known at the stop (None: no best known yet, so the audit does not count). A finished
    fitness that is not finite (a failed re-run) is no false stop."""
    if best_known is None:
        return None
    if fitness is None or not math.isfinite(float(fitness)):
        return False
    return sign(direction) * (float(fitness) - float(best_known)) > 0


def knob_value(stopper: Stopper) -> float | None:
    """The value of a stopper's knob (gesp: ``t_grace`` in steps; percentile and median:
    ``q``; rungs: ``eta``; no_gain: ``ratio``; None: a stopper without one)."""
    if isinstance(stopper, GESP):
        return float(stopper.t_grace)
    if isinstance(stopper, Percentile):
        return float(stopper.q)
    if isinstance(stopper, Rungs):
        return float(stopper.eta)
    if isinstance(stopper, NoGain):
        return float(stopper.ratio)
    return None
