"""A stopper whose knob a risk budget moves between generations (``gesp_evo.stopping.risk``).

``Calibrated`` holds the stopper built at the current setting and every evaluation its ``end``
saw. ``retune(value)`` rebuilds the stopper at the new setting and replays those ends in their
order, so the stopper at a setting is always exactly the one a fresh stopper with that knob
would be after the same evaluations (a ``rungs`` with a new ``eta`` has new rungs, so nothing
less than a replay would do). Everything else goes to the stopper inside; a worker gets its
frozen copy, never the wrapper.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator, Mapping
from dataclasses import dataclass
from typing import Any

from gesp_evo.stopping.base import FinishedEvaluation, Outcome, Stopper, as_outcome
from gesp_evo.stopping.risk import Ladder


@dataclass
class Ended:
    """What ``end`` saw of one evaluation (``FinishedEvaluation``), kept for replays."""

    fitness: float
    steps: int
    outcome: Outcome
    eligible: bool
    curve: Any


def _number(x: Any) -> float | str:
    x = float(x)
    return x if x == x and abs(x) != float("inf") else repr(x)  # JSON-safe: 'inf', 'nan'


class Calibrated(Stopper):
    """A stopper rebuilt by ``build(setting)`` at each new setting (see the module docstring).

    Args:
        build: makes the stopper at a value of its knob.
        ladder: the knob's settings; the first is ``ladder.start``'s.
        risk: the budget the settings are chosen under (``gesp_evo.stopping.risk.replay``).
    """

    def __init__(self, build: Callable[[float], Stopper], ladder: Ladder, risk: float) -> None:
        self._build = build
        self.ladder, self.risk = ladder, risk
        self.setting = ladder.setting(ladder.start)
        self.inner = build(self.setting)
        super().__init__(self.inner.direction)
        self.history: list[Ended] = []

    @property
    def name(self) -> str:  # type: ignore[override]
        return self.inner.name

    @property
    def eligible_when_stopped(self) -> bool:  # type: ignore[override]
        return self.inner.fired().eligible_when_stopped

    def retune(self, setting: float) -> None:
        """Move to ``setting``: the stopper there, after every evaluation ended so far."""
        if setting == self.setting:
            return
        inner = self._build(setting)
        for ev in self.history:
            inner.end(ev)
        self.inner, self.setting = inner, setting

    def begin(self) -> None:
        self.inner.begin()

    def report(self, t: int, f: float, info: Mapping[str, Any] | None = None) -> bool:
        return self.inner.report(t, f, info)

    def end(self, evaluation: FinishedEvaluation) -> None:
        curve = None if evaluation.curve is None else [float(x) for x in evaluation.curve]
        self.history.append(Ended(float(evaluation.fitness), int(evaluation.steps),
                                  as_outcome(evaluation.outcome), bool(evaluation.eligible),
                                  curve))
        self.inner.end(evaluation)

    def fired(self) -> Stopper:
        return self.inner.fired()

    def leaves(self) -> Iterator[Stopper]:
        yield from self.inner.leaves()

    def frozen(self) -> Stopper:
        return self.inner.frozen()

    def state_dict(self) -> dict[str, Any]:
        return {"setting": self.setting, "history": [
            [_number(e.fitness), e.steps, e.outcome, e.eligible,
             None if e.curve is None else [_number(x) for x in e.curve]]
            for e in self.history]}

    def load_state_dict(self, state: Mapping[str, Any]) -> None:
        self.history = [Ended(float(f), int(s), as_outcome(o), bool(e),
                              None if c is None else [float(x) for x in c])
                        for f, s, o, e, c in state.get("history", [])]
        self.setting = state["setting"]
        self.inner = self._build(self.setting)
        for ev in self.history:
            self.inner.end(ev)

    def __repr__(self) -> str:
        return f"Calibrated({self.inner!r}, setting={self.setting!r})"
