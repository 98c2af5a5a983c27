"""A stopping rule of one's own: ``Plateau`` stops an evaluation whose objective has stalled.

It lives in a module of its own, not in the script that runs it, so a run given it records
where it comes from (``plateau:Plateau`` and its ``patience``) and ``gesp-evo resume`` can
build it again: a class defined in ``__main__`` cannot be imported by another process.
"""

from __future__ import annotations

import math
from typing import Any

from gesp_evo.stopping import Stopper


class Plateau(Stopper):
    """Stop after ``patience`` steps without a new best value of ``f``."""

    name = "plateau"
    eligible_when_stopped = True

    def __init__(self, patience: int) -> None:
        super().__init__("maximize")
        self.patience = patience
        self._best = -math.inf
        self._since = 0

    def begin(self) -> None:
        self._best, self._since = -math.inf, 0

    def report(self, t: int, f: float, info: Any = None) -> bool:
        if f > self._best:
            self._best, self._since = f, 0
            return False
        self._since += 1
        return self._since >= self.patience
