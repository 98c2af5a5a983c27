"""Physics acceptance tests of the 2D world: resting, joint limits, servo, ground, energy."""

from __future__ import annotations

import math

import numpy as np
import pytest

from gesp_evo.environments.modular2d.body import (
    BodySpec,
    ModuleParams,
    Node,
    Oscillator,
    single_module_body,
)
from gesp_evo.environments.modular2d.builder import PhysicsParams
from gesp_evo.environments.modular2d.env import Modular2DEnv
from gesp_evo.environments.modular2d.oscillator import OscillatorBank
from gesp_evo.environments.modular2d.random_bodies import random_body
from gesp_evo.environments.modular2d.terrain import load_terrain

#: Bounds for "energy does not blow up": the fastest legitimate motion is a fall of ~2.5 m
#: (7 m/s) or a module swung by a saturated servo (<= ~9 rad/s relative) at ~1 m.
MAX_SPEED = 25.0  # m/s, any body
MAX_SPIN = 60.0  # rad/s, any body


def _box(w=0.2, h=0.8, angle=math.pi / 2) -> ModuleParams:
    return ModuleParams("rect", width=w, height=h, angle=angle)


@pytest.mark.parametrize("module", [_box(0.5, 0.5), _box(0.2, 0.8)], ids=["square", "tall"])
def test_single_module_stays_at_spawn_x(module):
    env = Modular2DEnv(single_module_body(module), "flat")
    env.reset()
    worst = 0.0
    for _ in range(4800):
        x = env.step(0)[4]["objective"]
        worst = max(worst, abs(x - 5.0))
    assert worst < 1e-4
    assert abs(env.built.root.angle) < 1e-3


def _chain(n: int, offsets=(math.pi, -math.pi)) -> BodySpec:
    nodes = [Node(_box())] + [
        Node(_box(), parent=i, site="left", oscillator=1 + i % len(offsets)) for i in range(n - 1)
    ]
    oscs = [Oscillator()] + [Oscillator(offset=o) for o in offsets]
    return BodySpec(tuple(nodes), tuple(oscs))


def _max_limit_violation(env: Modular2DEnv, frames: int, action=None) -> float:
    worst = 0.0
    lim = env.params.joint_limit
    for t in range(frames):
        a = 0 if action is None else action(t)
        env.step(a)
        worst = max(worst, float(np.abs(env.joint_angles()).max()) - lim)
    return worst


def test_joints_hold_their_limits_when_driven_past():
    # six boxes whose targets are +-pi: every joint is pushed into a limit with 50 N m
    env = Modular2DEnv(_chain(6), "flat")
    env.reset()
    assert _max_limit_violation(env, 1000) < 0.1


def test_joint_limits_with_closed_loop_targets_flipping():
    env = Modular2DEnv(_chain(6), "flat", control="closed_loop")
    env.reset()
    n = env.action_space.shape[0]

    def flip(t):
        sign = 1.0 if (t // 60) % 2 == 0 else -1.0
        return np.array([sign * math.pi * (-1) ** k for k in range(n)], dtype=np.float32)

    assert _max_limit_violation(env, 900, flip) < 0.1


def _two_modules(osc: Oscillator) -> BodySpec:
    return BodySpec(
        (Node(_box(0.5, 0.5)), Node(_box(), parent=0, site="left", oscillator=1)),
        (Oscillator(), osc),
    )


def test_motor_with_target_zero_holds_its_joint():
    env = Modular2DEnv(_two_modules(Oscillator()), "flat")
    env.reset()
    angles = []
    for _ in range(600):
        env.step(0)
        angles.append(env.joint_angles()[0])
    assert np.abs(angles).max() < 0.05  # through the landing
    assert np.abs(angles[100:]).max() < 0.01  # once settled


def test_servo_moves_joint_towards_target():
    # the sign convention of pymunk's SimpleMotor is the opposite of Box2D's
    for target in (0.6, -0.6):
        env = Modular2DEnv(_two_modules(Oscillator(offset=target)), "flat")
        env.reset()
        for _ in range(300):
            env.step(0)
        assert env.joint_angles()[0] == pytest.approx(target, abs=0.02)


def test_no_module_falls_through_rough_ground_and_energy_stays_bounded():
    terrain = load_terrain("rough_seed4")
    rng = np.random.default_rng(2024)
    xs, ys = terrain.points[:, 0], terrain.points[:, 1]
    worst_depth, top_speed, top_spin = -math.inf, 0.0, 0.0
    for _k in range(100):
        body = random_body(rng, int(rng.integers(1, 11)))
        # drop over the rough part (not the flat pad): 2 m above the highest ground nearby
        x0 = float(rng.uniform(12.0, 85.0))
        near = (xs > x0 - 4) & (xs < x0 + 4)
        y0 = float(ys[near].max()) + 2.0
        params = PhysicsParams(spawn=(x0, y0), prune_height=y0 - 2.0)
        env = Modular2DEnv(body, terrain, mode="test", physics=params)
        env.reset()
        for t in range(120):
            env.step(0)
            if t % 3:
                continue
            st = env.body_states()
            ground = np.interp(st[:, 0], xs, ys)
            over = (st[:, 0] > xs[0]) & (st[:, 0] < xs[-1])
            if over.any():
                worst_depth = max(worst_depth, float((ground - st[:, 1])[over].max()))
            top_speed = max(top_speed, float(np.hypot(st[:, 3], st[:, 4]).max()))
            top_spin = max(top_spin, float(np.abs(st[:, 5]).max()))
    # a module centre never gets below the surface (every module is >= 0.1 m thick)
    assert worst_depth < 0.0, worst_depth
    assert top_speed < MAX_SPEED and top_spin < MAX_SPIN, (top_speed, top_spin)


def test_oscillator_bank_accumulates_phase_and_restarts():
    osc = Oscillator(amplitude=0.5, phase=0.3, frequency=0.07, offset=-0.2)
    bank = OscillatorBank([Oscillator(), osc], active=[1])
    state = 0.0
    for _ in range(50):
        targets = bank.step()
        state += 0.07
        assert targets[1] == 0.5 * math.sin(state + 0.3) - 0.2
    bank.reset()
    assert bank.states[1] == 0.0 and bank.step()[1] == 0.5 * math.sin(0.07 + 0.3) - 0.2
