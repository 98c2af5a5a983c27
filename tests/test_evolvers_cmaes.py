"""CMA-ES learner (pycma) and the linear/MLP policies it drives on classic control."""

from __future__ import annotations

from types import SimpleNamespace

import gymnasium as gym
import numpy as np
import pytest

from gesp_evo.controllers.linear import MLPPolicy
from gesp_evo.errors import PolicyShapeError
from gesp_evo.evolvers.base import ranks
from gesp_evo.evolvers.cmaes import CMAES


def ev(f, outcome="completed", eligible=True):
    return SimpleNamespace(fitness=f, outcome=outcome, eligible=eligible, steps=1)


def sphere_run(seed: int, gens: int = 15) -> tuple[CMAES, list[np.ndarray]]:
    learner = CMAES(5, np.random.default_rng(seed), sigma0=0.5, x0=np.ones(5))
    asked = []
    for _ in range(gens):
        xs = learner.ask()
        asked.append(np.array(xs))
        learner.tell(xs, [ev(-float(np.sum(x**2))) for x in xs])
    return learner, asked


def test_cmaes_maximises_and_is_deterministic_without_global_state():
    before = np.random.get_state()[1].copy()  # noqa: NPY002  (checking it is untouched)
    a, xa = sphere_run(0)
    b, xb = sphere_run(0)
    assert np.array_equal(np.random.get_state()[1], before)  # noqa: NPY002
    assert all(np.array_equal(p, q) for p, q in zip(xa, xb, strict=True))
    assert a.best[1] > -0.5  # started at -5
    _, xc = sphere_run(1)
    assert not np.array_equal(xa[0], xc[0])


def test_cmaes_state_round_trip_continues_identically():
    a, _ = sphere_run(3, gens=5)
    state = a.state_dict()
    b = CMAES(5, np.random.default_rng(99), sigma0=0.5)
    b.load_state_dict(state)
    xa, xb = a.ask(), b.ask()
    assert all(np.array_equal(p, q) for p, q in zip(xa, xb, strict=True))


def test_best_ignores_ineligible_and_failed():
    learner = CMAES(2, np.random.default_rng(0))
    xs = learner.ask()
    evs = [ev(-1.0)] + [ev(100.0, "stopped", False)] + [ev(float("nan"), "failed", False)]
    evs += [ev(-2.0)] * (len(xs) - 3)
    learner.tell(xs, evs)
    assert learner.best[1] == -1.0 and np.array_equal(learner.best[0], xs[0])
    with pytest.raises(ValueError):
        learner.tell(xs, evs)  # no pending ask


def test_censoring_ranks():
    evs = [ev(1.0), ev(5.0, "stopped", False), ev(1.0), ev(9.0, "failed", False)]
    assert ranks(evs, "value_at_stop") == [1.0, 0.0, 1.0, 3.0]
    assert ranks(evs, "rank_below_completed") == [0.0, 2.0, 0.0, 3.0]
    assert ranks(evs, "value_at_stop", sign=-1.0) == [0.0, 2.0, 0.0, 3.0]


def test_linear_policy_shapes_and_actions():
    env = gym.make("Pendulum-v1")
    p = MLPPolicy(env.observation_space, env.action_space)
    assert p.n_params == 4  # 3 inputs + bias -> 1 torque
    p.set_params(np.array([0.0, 0.0, 0.0, 100.0]))
    a = p(np.zeros(3, dtype=np.float32))
    assert a.shape == (1,) and a.dtype == np.float32 and a[0] == pytest.approx(2.0)
    cart = gym.make("CartPole-v1")
    q = MLPPolicy(cart.observation_space, cart.action_space, hidden=(4,))
    assert q.n_params == (4 + 1) * 4 + (4 + 1) * 1
    q.set_params(np.zeros(q.n_params))
    assert q(np.zeros(4)) in (0, 1)
    with pytest.raises(PolicyShapeError, match="parameters"):
        q.set_params(np.zeros(3))


def test_ranks_do_not_trigger_value_based_restarts():
    learner, _ = sphere_run(0, gens=60)
    assert learner.restarts == 0 and learner.generation == 60
    assert learner.best[1] > -1e-6  # converged on the sphere instead of restarting
