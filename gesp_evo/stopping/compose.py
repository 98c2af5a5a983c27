"""Composition of stoppers."""

from __future__ import annotations

from collections.abc import Iterator, Mapping
from typing import Any

from gesp_evo.errors import StopperError
from gesp_evo.stopping.base import FinishedEvaluation, Stopper


class AnyOf(Stopper):
    """Stop as soon as any of the given stoppers says so (checked in the order given).

    ``fired()`` names the child that stopped the evaluation, and its ``eligible_when_stopped``
    decides eligibility: GESP alongside a task's own stopper stays ineligible only when GESP
    itself fired. ``end`` reaches every child, so a GESP inside learns as it would alone.
    """

    def __init__(self, *stoppers: Stopper) -> None:
        if not stoppers:
            raise StopperError("AnyOf needs at least one stopper")
        directions = {s.direction for s in stoppers}
        if len(directions) != 1:
            raise StopperError(f"AnyOf children disagree on direction: {sorted(directions)}")
        super().__init__(stoppers[0].direction)
        self.stoppers: tuple[Stopper, ...] = tuple(stoppers)
        self.name = "any(" + ",".join(s.name for s in stoppers) + ")"
        self._fired: Stopper = stoppers[0]

    @property
    def eligible_when_stopped(self) -> bool:  # type: ignore[override]
        return self._fired.fired().eligible_when_stopped

    def leaves(self) -> Iterator[Stopper]:
        for s in self.stoppers:
            yield from s.leaves()

    def begin(self) -> None:
        for s in self.stoppers:
            s.begin()

    def report(self, t: int, f: float, info: Mapping[str, Any] | None = None) -> bool:
        for s in self.stoppers:
            if s.report(t, f, info):
                self._fired = s
                return True
        return False

    def end(self, evaluation: FinishedEvaluation) -> None:
        for s in self.stoppers:
            s.end(evaluation)

    def fired(self) -> Stopper:
        return self._fired.fired()

    def frozen(self) -> AnyOf:
        return AnyOf(*(s.frozen() for s in self.stoppers))

    def state_dict(self) -> dict[str, Any]:
        return {"children": [s.state_dict() for s in self.stoppers]}

    def load_state_dict(self, state: Mapping[str, Any]) -> None:
        children = state.get("children", [])
        if len(children) != len(self.stoppers):
            raise StopperError(
                f"checkpoint has {len(children)} stoppers, this AnyOf has {len(self.stoppers)}"
            )
        for s, st in zip(self.stoppers, children, strict=True):
            s.load_state_dict(st)

    def __repr__(self) -> str:
        return "AnyOf(" + ", ".join(repr(s) for s in self.stoppers) + ")"
