"""Open-loop sine oscillators of the 2D creatures (docs/modular2d.md, "Oscillators and servo").

Each frame every oscillator advances its phase state by its frequency (rad/frame) and yields the
joint target ``amplitude * sin(state + phase) + offset``. The state is accumulated by repeated
addition, as in the original, rather than computed as ``t * frequency``, so long runs round the
same way. The bank is plain Python on purpose: with at most a few dozen oscillators per body,
list arithmetic is cheaper than numpy's per-call overhead at 50 Hz control steps.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

from gesp_evo.environments.modular2d.body import Oscillator


def servo_speed(target: float, angle: float, gain: float = 1.9) -> float:
    """The original P-servo: the joint speed ``gain * (target - angle)`` that moves ``angle``
    towards ``target``."""
    return gain * (target - angle)


class OscillatorBank:
    """The oscillators of one body, stepped together once per frame.

    ``targets`` is a list reused across frames (index = oscillator index); only the oscillators
    listed in ``active`` are advanced, since unused ones drive nothing (the root's oscillator in
    the original is updated but drives no joint, which has no observable effect).
    """

    def __init__(self, oscillators: Sequence[Oscillator], active: Sequence[int] | None = None):
        self.oscillators = tuple(oscillators)
        idx = range(len(self.oscillators)) if active is None else sorted(set(active))
        for i in idx:
            if not 0 <= i < len(self.oscillators):
                raise IndexError(f"oscillator index {i} out of range")
        self.active = tuple(idx)
        self._params = [
            (
                i,
                self.oscillators[i].amplitude,
                self.oscillators[i].phase,
                self.oscillators[i].frequency,
                self.oscillators[i].offset,
            )
            for i in self.active
        ]
        self.targets: list[float] = [0.0] * len(self.oscillators)
        self.states: list[float] = [0.0] * len(self.oscillators)
        self.reset()

    def reset(self) -> None:
        """Restart every phase state at 0 (every episode starts from a fresh copy of the body)."""
        for i in range(len(self.states)):
            self.states[i] = 0.0
        for i, amp, phase, _freq, off in self._params:
            self.targets[i] = amp * math.sin(phase) + off

    def step(self) -> list[float]:
        """Advance one frame and return the targets (the same list object every call)."""
        states = self.states
        targets = self.targets
        sin = math.sin
        for i, amp, phase, freq, off in self._params:
            s = states[i] + freq
            states[i] = s
            targets[i] = amp * sin(s + phase) + off
        return targets
