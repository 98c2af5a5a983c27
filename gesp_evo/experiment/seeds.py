"""Every seed of a run, from the run seed and a spawn key: the one home of the key layout.

A run's randomness is ``numpy.random.SeedSequence(seed, spawn_key=...)`` with these roots:

- ``(0,)``: the (outer) learner's generator;
- ``(1, g, i)``: the environment of flat evaluation ``i`` of generation ``g``;
- ``(2, g, i, ...)``: the inner run of body ``i`` of outer generation ``g`` (nested runs):
  ``(2, g, i, 0)`` its learner, ``(2, g, i, 1, h, j)`` its inner evaluation ``(h, j)`` and
  ``(2, g, i, 2)`` the no-stopping re-evaluation of its best controller;
- ``(3, rank)``: the two-phase retraining of the ``rank``-th best body (same layout below it).

No seed depends on which worker runs a task or in what order tasks finish. The no-stopping
re-evaluations of a run's best start from the fixed seeds ``REEVAL_SEED_BASE + episode``.
"""

from __future__ import annotations

import numpy as np

LEARNER_ROOT = 0
EVAL_ROOT = 1
INNER_ROOT = 2
RETRAIN_ROOT = 3

#: below a body's key: its learner, its inner evaluations, its best controller's re-evaluation
BODY_LEARNER = 0
BODY_EVAL = 1
BODY_REEVAL = 2

#: seeds of the fixed start states used for the no-stopping re-evaluations
REEVAL_SEED_BASE = 1_000_003


def spawn_seed(seed: int, *key: int) -> int:
    """One 32-bit seed from the run seed and a spawn key."""
    ss = np.random.SeedSequence(seed, spawn_key=tuple(key))
    return int(ss.generate_state(1, dtype=np.uint32)[0])


def spawn_rng(seed: int, *key: int) -> np.random.Generator:
    """A PCG64 generator from the run seed and a spawn key."""
    return np.random.Generator(np.random.PCG64(np.random.SeedSequence(seed, spawn_key=tuple(key))))


def learner_rng(seed: int) -> np.random.Generator:
    """The generator of a run's (outer) learner."""
    return spawn_rng(seed, LEARNER_ROOT)


def eval_seed(seed: int, generation: int, index: int) -> int:
    """The environment seed of one flat evaluation (independent of workers and order)."""
    return spawn_seed(seed, EVAL_ROOT, generation, index)


def body_key(generation: int, index: int) -> tuple[int, ...]:
    """The spawn key of body ``index`` of outer generation ``generation``."""
    return (INNER_ROOT, generation, index)


def retrain_key(rank: int) -> tuple[int, ...]:
    """The spawn key of the two-phase retraining of the ``rank``-th best body."""
    return (RETRAIN_ROOT, rank)


def body_learner_rng(seed: int, key: tuple[int, ...]) -> np.random.Generator:
    """The generator of a body's inner learner."""
    return spawn_rng(seed, *key, BODY_LEARNER)


def inner_eval_seed(seed: int, key: tuple[int, ...], generation: int, index: int) -> int:
    """The environment seed of inner evaluation ``(generation, index)`` of a body."""
    return spawn_seed(seed, *key, BODY_EVAL, generation, index)


def body_reeval_seed(seed: int, key: tuple[int, ...]) -> int:
    """The environment seed of a body's best-controller re-evaluation."""
    return spawn_seed(seed, *key, BODY_REEVAL)
