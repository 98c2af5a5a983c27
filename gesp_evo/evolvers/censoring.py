"""How a learner ranks a generation when some evaluations were cut short.

A stopped evaluation has only a partial objective. Two documented policies:

- ``value_at_stop`` (the paper's default): the partial value enters the ranking as if it were
  final. With a decreasing objective (Pendulum) this rewards being stopped early, the paper's
  "Issue 2".
- ``rank_below_completed``: every stopped solution ranks below every solution that was not
  stopped in the same generation; stopped ones are ordered among themselves by partial value.

Failed evaluations always rank last. Rankings are returned as "scores", larger is better, that
preserve exactly this order (ties keep equal scores).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Literal, Protocol

Censoring = Literal["value_at_stop", "rank_below_completed"]
CENSORING_POLICIES: tuple[str, ...] = ("value_at_stop", "rank_below_completed")


class _Scored(Protocol):
    fitness: float
    outcome: str


def check_censoring(policy: str) -> Censoring:
    """Validate a censoring policy name."""
    if policy not in CENSORING_POLICIES:
        raise ValueError(f"censoring must be one of {CENSORING_POLICIES}, got {policy!r}")
    return policy  # type: ignore[return-value]


def rank_scores(
    evaluations: Sequence[_Scored], policy: Censoring = "value_at_stop", sign: float = 1.0
) -> list[tuple[int, float]]:
    """Sort keys (tier, signed fitness), larger is better, for each evaluation in order.

    Tier 0 is failed, 1 is stopped under ``rank_below_completed``, 2 is everything else.
    ``sign`` is -1 for minimisation.
    """
    check_censoring(policy)
    keys = []
    for ev in evaluations:
        value = sign * float(ev.fitness)
        if ev.outcome == "failed" or math.isnan(value):
            keys.append((0, -math.inf))
        elif ev.outcome == "stopped" and policy == "rank_below_completed":
            keys.append((1, value))
        else:
            keys.append((2, value))
    return keys


def ranks(
    evaluations: Sequence[_Scored], policy: Censoring = "value_at_stop", sign: float = 1.0
) -> list[float]:
    """Rank of each evaluation, 0 for the best (ties share the lower rank)."""
    keys = rank_scores(evaluations, policy, sign)
    ordered = sorted(set(keys), reverse=True)
    position: dict[tuple[int, float], float] = {}
    seen = 0
    for key in ordered:
        position[key] = float(seen)
        seen += keys.count(key)
    return [position[k] for k in keys]
