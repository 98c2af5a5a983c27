"""``StopperWrapper``: apply any stopper to any gymnasium environment.

For users who drive their own loop (an RL library, a hand-written ES): wrap the env and an
episode ends with ``truncated=True`` and ``info["stopped_by"]`` when the stopper fires. At the
end of each episode the wrapper calls ``stopper.end`` with a small record of it, so a GESP inside
learns its reference exactly as it does under ``gesp_evo.evaluation.rollout``.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, SupportsFloat

import gymnasium as gym
import numpy as np

from gesp_evo.stopping import COMPLETED, STOPPED, TERMINATED, Outcome, Stopper

Objective = Callable[[dict[str, Any], float], float]


@dataclass
class EpisodeRecord:
    """What ``Stopper.end`` is told about an episode the wrapper watched."""

    fitness: float
    steps: int
    outcome: Outcome
    eligible: bool
    curve: np.ndarray
    stopped_by: str | None = None


class StopperWrapper(gym.Wrapper):
    """End episodes early with ``stopper``.

    Args:
        env: any gymnasium env.
        stopper: the stopping criterion.
        objective: ``objective(info, cumulative_reward) -> f[t]``; by default
            ``info["objective"]`` when the env provides it, else the cumulative reward.
    """

    def __init__(self, env: gym.Env, stopper: Stopper, objective: Objective | None = None):
        super().__init__(env)
        self.stopper = stopper
        self.objective = objective
        self._t = 0
        self._cum = 0.0
        self._curve: list[float] = []
        self._open = False
        self.last_episode: EpisodeRecord | None = None

    def reset(self, **kwargs: Any) -> tuple[Any, dict[str, Any]]:
        if self._open:  # the previous episode was abandoned mid-way: it never completed
            self._close(TERMINATED, eligible=False)
        obs, info = self.env.reset(**kwargs)
        self._t = 0
        self._cum = 0.0
        self._curve = []
        self._open = True
        self.stopper.begin()
        return obs, info

    def step(self, action: Any) -> tuple[Any, SupportsFloat, bool, bool, dict[str, Any]]:
        obs, reward, terminated, truncated, info = self.env.step(action)
        self._t += 1
        self._cum += float(reward)
        if self.objective is not None:
            f = float(self.objective(info, self._cum))
        else:
            f = float(info.get("objective", self._cum))
        self._curve.append(f)
        if terminated:
            self._close(TERMINATED)
        elif truncated:
            self._close(COMPLETED)
        elif self.stopper.report(self._t, f, info):
            fired = self.stopper.fired()
            info = {**info, "stopped_by": fired.name}
            truncated = True
            self._close(STOPPED, eligible=fired.eligible_when_stopped, stopped_by=fired.name)
        return obs, reward, terminated, truncated, info

    def _close(self, outcome: Outcome, eligible: bool = True, stopped_by: str | None = None) -> None:
        self._open = False
        if not self._curve:
            return
        record = EpisodeRecord(
            fitness=self._curve[-1], steps=self._t, outcome=outcome, eligible=eligible,
            curve=np.asarray(self._curve, dtype=np.float64), stopped_by=stopped_by,
        )
        self.last_episode = record
        self.stopper.end(record)
