"""The compiled servo loop (``_servo.c``) against the Python loop it replaces.

The C loop must be a pure speed-up: the same oscillator arithmetic, servo, joint-limit clamp,
physics step and landing pass in the same order, so every trajectory is bit-identical (float64) to the
Python loop's, in open and closed loop, through hard landings (impact boost) and the kill.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

import gesp_evo.environments.modular2d.env as env_mod
from gesp_evo.environments.modular2d.builder import PhysicsParams
from gesp_evo.environments.modular2d.env import Modular2DEnv
from gesp_evo.environments.modular2d.random_bodies import random_body


def test_compiled_loop_is_built_and_used():
    """pip install builds it; if this fails the world silently runs ~1.7x slower."""
    assert env_mod.COMPILED_LOOP, "gesp_evo/environments/modular2d/_servo.c was not compiled"
    env = Modular2DEnv(random_body(np.random.default_rng(0), 5), "flat")
    env.reset()
    assert env._servo is not None
    env.use_compiled = False
    env.reset()
    assert env._servo is None


def _trajectory(body, compiled: bool, control: str, frames: int, terrain: str, mode: str):
    env = Modular2DEnv(body, terrain, mode=mode, t_max=frames, control=control)
    env.use_compiled = compiled
    obs, _ = env.reset()
    xs, states = [], []
    for t in range(frames):
        if control == "closed_loop":  # a deterministic feedback law, different every frame
            n = len(obs) // 2
            action = np.sin(3.0 * obs[:n] + 0.01 * t) * 2.0
        else:
            action = 0
        obs, x, terminated, truncated, _ = env.step(action)
        xs.append(x)
        if t % 50 == 0:
            states.append(env.body_states())
        if terminated or truncated:
            break
    boosted = env._boost.count if env._boost is not None else 0
    return np.array(xs), np.array(states), boosted, env.land_events


@pytest.mark.parametrize("modules", [1, 2, 7, 15, 40])
@pytest.mark.parametrize("control", ["open_loop", "closed_loop"])
def test_bit_identical_to_python_loop(modules, control):
    body = random_body(np.random.default_rng(100 + modules), modules)
    fast = _trajectory(body, True, control, 600, "rough_seed4", "test")
    slow = _trajectory(body, False, control, 600, "rough_seed4", "test")
    assert len(fast[0]) == len(slow[0]) == 600
    assert np.array_equal(fast[0], slow[0])  # float64 objective, every frame
    assert np.array_equal(fast[1], slow[1])  # positions, angles and velocities of every module
    assert fast[2] == slow[2]  # the same frames took the impact boost
    assert fast[3] == slow[3] > 0  # the same landings went through the landing (TOI) pass


def test_bit_identical_through_the_kill_in_train_mode():
    """A body that walks backwards past x = 0 on the rough terrain dies at the same frame."""
    rng = np.random.default_rng(7)
    backwards = [random_body(rng, 6) for _ in range(26)][-1]  # this one walks backwards
    fast = _trajectory(backwards, True, "open_loop", 4800, "rough_seed4", "train")
    slow = _trajectory(backwards, False, "open_loop", 4800, "rough_seed4", "train")
    assert np.array_equal(fast[0], slow[0])
    assert len(fast[0]) < 4800 and fast[0][-1] > 0.0  # killed; f is the last positive x


def test_oscillator_targets_match_the_python_bank():
    body = random_body(np.random.default_rng(3), 9)
    env = Modular2DEnv(body, "flat")
    env.reset()
    bank = env._bank
    for _ in range(250):
        env.step(0)
        expected = list(bank.step())
        got = env._servo.targets
        for i in bank.active:
            assert got[i] == expected[i]


def test_servo_loop_rejects_bad_input():
    env = Modular2DEnv(random_body(np.random.default_rng(1), 4), "flat")
    env.reset()
    good = env._servo
    assert good is not None
    loop_type = type(good)
    with pytest.raises(RuntimeError, match="not initialised"):
        loop_type.__new__(loop_type).frame()
    kwargs = dict(keepalive=None, space=1, functions=[1] * 11, bodies=[1, 1], parent=[0],
                  child=[5], ref=[0.0], osc=[0], motors=[1], oscillators=[(1.0, 0.0, 0.1, 0.0)],
                  active=[0], gain=1.9, dt=0.02, limit=math.inf, slop=0.0, root=0)
    with pytest.raises(IndexError, match=r"child\[0\] = 5 out of range"):
        loop_type(**kwargs)
    with pytest.raises(ValueError, match="functions: expected 11 items"):
        loop_type(**{**kwargs, "child": [1], "functions": [1] * 10})
    ground = ([0.0, 1.0], [5.0, 5.0], [0.0], [0.0], [1.0])
    with pytest.raises(ValueError, match="shapes: expected 2 items"):  # one per body
        loop_type(**{**kwargs, "child": [1], "ground": ground, "shapes": [(0, 0.1, 0.4, 0.02,
                                                                           0.16, 0.01)]})
    with pytest.raises(ValueError, match="dt must be > 0"):
        loop_type(**{**kwargs, "child": [1], "dt": 0.0})
    with pytest.raises(ValueError, match=r"oscillator \(amplitude"):
        loop_type(**{**kwargs, "child": [1], "oscillators": [(1.0, 0.0)]})
    closed = Modular2DEnv(random_body(np.random.default_rng(1), 4), "flat", control="closed_loop")
    closed.reset()
    n = closed.action_space.shape[0]
    with pytest.raises(ValueError, match=f"expected {n} joint targets"):
        closed.step(np.zeros(n + 1))


def test_bit_identical_with_sub_steps():
    """Sub-stepping (opt-in, ``PhysicsParams.substeps``): the compiled loop and the Python
    loop step, land and boost the same way, frame for frame."""
    body = random_body(np.random.default_rng(121), 12)
    params = PhysicsParams(substeps=3, substep_iterations=8, substep_min_joints=5)
    runs = []
    for compiled in (True, False):
        env = Modular2DEnv(body, "rough_seed4", mode="test", t_max=400, physics=params)
        env.use_compiled = compiled
        env.reset()
        assert env.space.iterations == 8 and env.runs_compiled == compiled
        xs = [env.step(0)[1] for _ in range(400)]
        runs.append((xs, env.body_states(), env._boost.count, env.land_events))
    assert runs[0][0] == runs[1][0]
    assert np.array_equal(runs[0][1], runs[1][1])
    assert runs[0][2] == runs[1][2] and runs[0][3] == runs[1][3] > 0
    one = Modular2DEnv(body, "rough_seed4", mode="test", t_max=400)
    one.reset()
    assert [one.step(0)[1] for _ in range(400)] != runs[0][0]  # the sub-steps did run


def test_a_lone_module_sleeps_where_it_landed():
    """A creature without joints sleeps once at rest, as Box2D's bodies do (its frames then
    cost little); a sleeping box keeps x, and both loops agree bit for bit."""
    body = random_body(np.random.default_rng(5), 1)
    curves = []
    for compiled in (True, False):
        env = Modular2DEnv(body, "rough_seed4", mode="test", t_max=600)
        env.use_compiled = compiled
        env.reset()
        curves.append([env.step(0)[1] for _ in range(600)])
        assert env.built.root.is_sleeping
    assert curves[0] == curves[1]
    assert len(set(curves[0][-100:])) == 1 and abs(curves[0][-1] - 5.0) < 1e-3
    awake = Modular2DEnv(body, "rough_seed4", mode="test", t_max=600,
                         physics=PhysicsParams(lone_sleep_time=0.0))
    awake.reset()
    for _ in range(600):
        awake.step(0)
    assert not awake.built.root.is_sleeping
