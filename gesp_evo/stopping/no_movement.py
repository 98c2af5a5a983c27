"""``NoMovement``: M-NIPES' problem-specific stop for robots that hardly move (docs/stopping.md).

``M_NIPES::finish_eval`` drops an evaluation when, after 10 s, the robot has moved (more than
1 mm in a control step) in at most 10 steps. With 0.1 s control steps that is: at the first
step ``t > after`` (``after = 100``), stop if the number of moving steps so far is
``<= max_moving_steps`` (10). Because the count only grows, the rule fires at step
``after + 1`` or never; with ``window`` set it instead counts moving steps among the last
``window`` steps and is checked at every step past ``after`` (a sliding variant).

Movement comes from the step ``info``: ``info[key] > min_displacement`` when ``key`` holds a
number (``"displacement"``, m per step, as the arena env reports), else ``bool(info[key])``
(e.g. ``"moved"``). A missing key counts as no movement. It is a rule of the task, so a solution
it stops stays eligible as the best.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from gesp_evo.errors import StopperError
from gesp_evo.stopping.base import Direction, Stopper


class NoMovement(Stopper):
    """Stop at step ``t > after`` when the robot moved in at most ``max_moving_steps`` steps.

    Args:
        after: grace period in control steps (100 = 10 s at 0.1 s).
        max_moving_steps: largest moving-step count that still stops (10).
        min_displacement: a step counts as moving when ``info[key]`` exceeds it (m; 1 mm).
        key: the info entry to read (``"displacement"`` or a boolean such as ``"moved"``).
        window: if set, count moving steps only over the last ``window`` steps.
    """

    name = "no_movement"
    eligible_when_stopped = True

    def __init__(self, after: int = 100, max_moving_steps: int = 10,
                 min_displacement: float = 0.001, key: str = "displacement",
                 window: int | None = None, direction: Direction = "maximize") -> None:
        super().__init__(direction)
        for label, v in (("after", after), ("max_moving_steps", max_moving_steps)):
            if isinstance(v, bool) or not isinstance(v, int) or v < 0:
                raise StopperError(f"{label} must be an integer >= 0, got {v!r}")
        if window is not None and (isinstance(window, bool) or not isinstance(window, int)
                                   or window < 1):
            raise StopperError(f"window must be a positive integer or None, got {window!r}")
        try:
            min_displacement = float(min_displacement)
        except (TypeError, ValueError):
            raise StopperError(f"min_displacement must be a number, got {min_displacement!r}"
                               ) from None
        if not min_displacement >= 0:
            raise StopperError(f"min_displacement must be >= 0, got {min_displacement!r}")
        self.after = after
        self.max_moving_steps = max_moving_steps
        self.min_displacement = min_displacement
        self.key = str(key)
        self.window = window
        self.begin()

    @classmethod
    def from_seconds(cls, control_dt: float, after_seconds: float = 10.0,
                     **kwargs: Any) -> NoMovement:
        """The rule with its grace period given in simulated seconds (``after`` in steps is
        ``round(after_seconds / control_dt)``; 100 for the defaults at 0.1 s)."""
        if not control_dt > 0:
            raise StopperError(f"control_dt must be > 0, got {control_dt!r}")
        return cls(after=int(round(after_seconds / control_dt)), **kwargs)

    def begin(self) -> None:
        self._moves = 0
        self._ring = [False] * self.window if self.window else None
        self._pos = 0

    def _moved(self, info: Mapping[str, Any] | None) -> bool:
        if info is None:
            return False
        v = info.get(self.key)
        if v is None:
            return False
        if isinstance(v, bool):
            return v
        try:
            return float(v) > self.min_displacement
        except (TypeError, ValueError):
            return bool(v)

    def report(self, t: int, f: float, info: Mapping[str, Any] | None = None) -> bool:
        moved = self._moved(info)
        ring = self._ring
        if ring is None:
            self._moves += moved
        else:
            self._moves += moved - ring[self._pos]
            ring[self._pos] = moved
            self._pos = (self._pos + 1) % len(ring)
        if t <= self.after:
            return False
        return self._moves <= self.max_moving_steps

    def __repr__(self) -> str:
        return (f"NoMovement(after={self.after}, max_moving_steps={self.max_moving_steps}, "
                f"min_displacement={self.min_displacement}, key={self.key!r}, "
                f"window={self.window})")
