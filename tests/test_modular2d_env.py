"""Modular2DEnv: gymnasium contract, determinism, modes, inputs, failures, rendering."""

from __future__ import annotations

import gc
import json
import math
import subprocess
import sys

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env
from pymunk._chipmunk_cffi import lib as _cp

import gesp_evo.environments  # noqa: F401  (registers the envs)
from gesp_evo.environments.modular2d.body import (
    BodySpec,
    BodySpecError,
    ModuleParams,
    Node,
    Oscillator,
    default_body,
    single_module_body,
)
from gesp_evo.environments.modular2d.builder import PhysicsParams
from gesp_evo.environments.modular2d.env import Modular2DEnv, body_counts
from gesp_evo.environments.modular2d.random_bodies import random_body
from gesp_evo.evaluation import rollout
from gesp_evo.stopping import FAILED, ProgressRate

ENV_ID = "gesp_evo/Modular2D-v0"


def _curve(body, frames=300, terrain="rough_seed4", **kw) -> np.ndarray:
    env = gym.make(ENV_ID, body=body, terrain=terrain, mode="test", t_max=frames, **kw)
    ev = rollout(env, None, None, frames)
    env.close()
    return ev.curve


def test_check_env_open_loop():
    env = gym.make(ENV_ID).unwrapped
    check_env(env, skip_render_check=True)


def test_check_env_closed_loop_and_render():
    body = random_body(np.random.default_rng(5), 4)
    env = Modular2DEnv(body, "flat", control="closed_loop", render_mode="rgb_array")
    check_env(env)
    obs, _ = env.reset()
    assert env.action_space.shape == (3,) and obs.shape == (6,)
    obs, _r, _te, _tr, info = env.step(np.zeros(3, dtype=np.float32))
    assert obs.dtype == np.float32 and isinstance(info["objective"], float)
    with pytest.raises(ValueError, match="joint targets"):
        env.step(np.zeros(2))


def test_default_body_and_objective_is_root_x():
    env = gym.make(ENV_ID)
    obs, info = env.reset()
    assert obs == 0 and info["objective"] == 5.0
    _obs, reward, terminated, truncated, info = env.step(0)
    assert isinstance(info["objective"], float) and reward == info["objective"]
    assert not terminated and not truncated
    assert env.unwrapped.body == default_body()


def test_same_curve_twice_in_one_process():
    body = random_body(np.random.default_rng(11), 8)
    a = _curve(body)
    b = _curve(body)
    env = Modular2DEnv(body, "rough_seed4", mode="test", t_max=300)
    c = rollout(env, None, None, 300).curve  # same env object, reset twice
    d = rollout(env, None, None, 300).curve
    for other in (b, c, d):
        assert np.array_equal(a, other)


def test_same_curve_in_a_fresh_process():
    body = random_body(np.random.default_rng(12), 6)
    here = _curve(body, frames=200)
    code = (
        "import sys, json, numpy as np, gymnasium as gym, gesp_evo\n"
        "from gesp_evo.environments.modular2d.body import BodySpec\n"
        "from gesp_evo.evaluation import rollout\n"
        "b = BodySpec.from_json(sys.stdin.read())\n"
        "env = gym.make('gesp_evo/Modular2D-v0', body=b, mode='test', t_max=200)\n"
        "print(json.dumps(rollout(env, None, None, 200).curve.astype(float).tolist()))\n"
    )
    out = subprocess.run(
        [sys.executable, "-c", code], input=body.to_json(), capture_output=True, text=True,
        check=True, timeout=120,
    )
    there = np.array(json.loads(out.stdout), dtype=np.float64)  # JSON keeps float64 exactly
    assert np.array_equal(here, there)


def test_body_inputs(tmp_path):
    body = random_body(np.random.default_rng(2), 3)
    path = tmp_path / "body.json"
    path.write_text(body.to_json())
    for given in (body, body.to_dict(), str(path), path, body.to_json()):
        assert Modular2DEnv(given, "flat").body == body
    env = Modular2DEnv(None, "flat")
    env.reset(options={"body": body})
    assert env.body == body and len(env.built.joints) == 2


def test_modes_and_truncation():
    env = Modular2DEnv(single_module_body(), "flat")
    assert env.t_max == 4800 and Modular2DEnv(None, "flat", mode="test").t_max == 10000
    env = Modular2DEnv(single_module_body(), "flat", t_max=5)
    env.reset()
    flags = [env.step(0)[3] for _ in range(5)]
    assert flags == [False] * 4 + [True]
    with pytest.raises(ValueError):
        Modular2DEnv(None, "flat", mode="race")
    with pytest.raises(ValueError):
        Modular2DEnv(None, "flat", control="brain")


def test_train_mode_terminates_when_root_x_below_zero():
    off_ground = PhysicsParams(spawn=(-1.0, 7.0))
    env = Modular2DEnv(single_module_body(), "flat", physics=off_ground)
    env.reset()
    _obs, r, terminated, _tr, info = env.step(0)
    # never at a positive x: the original's fitness stays at its initial 0, not the negative x
    assert terminated and info["root_x"] < 0 and info["objective"] == r == 0.0
    test_env = Modular2DEnv(single_module_body(), "flat", physics=off_ground, mode="test")
    ev = rollout(test_env, None, None, 100)
    assert ev.steps == 100 and ev.outcome == "completed"


def test_nan_simulation_is_a_failed_evaluation_not_a_crash():
    env = Modular2DEnv(random_body(np.random.default_rng(0), 3), "flat")

    class Saboteur:
        n = 0

        def reset(self):
            self.n = 0

        def __call__(self, obs):
            self.n += 1
            if self.n == 10:
                env.built.bodies[1].velocity = (math.nan, 0.0)
            return 0

    ev = rollout(env, Saboteur(), None, 100)
    assert ev.outcome == FAILED and ev.steps <= 12


@pytest.mark.parametrize(
    ("mutate", "needle"),
    [
        (lambda d: d["nodes"][1]["module"].update(kind="triangle"), "kind"),
        (lambda d: d["nodes"][1]["module"].update(width=-0.5), "positive"),
        (lambda d: d["nodes"][1].update(parent=2), "parent"),  # a cycle / forward reference
        (lambda d: d["nodes"].extend([d["nodes"][-1]] * 40), "limit"),
    ],
)
def test_bad_bodies_raise_body_spec_error(mutate, needle):
    d = random_body(np.random.default_rng(1), 3).to_dict()
    mutate(d)
    with pytest.raises(BodySpecError, match=needle):
        gym.make(ENV_ID, body=d)


def test_body_counts_prune_low_children():
    # alpha = pi turns the root's "left" site into its bottom face, so this chain hangs down:
    # node 1 (centre y 6.2) is built, node 2 (centre y 5.4, minus the 0.82 diagonal < 5) is
    # pruned, and node 3 goes with it although it would sit high enough on its own.
    down = ModuleParams("rect", width=0.2, height=0.8, angle=math.pi)
    spec = BodySpec(
        (
            Node(down),
            Node(down, parent=0, site="left"),
            Node(down, parent=1, site="top"),  # node 1 is upside down: its top points down
            Node(down, parent=2, site="left"),
        ),
        (Oscillator(),),
    )
    expected = {"n_tree_nodes": 4, "n_bodies": 2, "n_joints": 1}
    assert body_counts(spec) == expected
    assert Modular2DEnv(spec, "flat").body_counts() == expected


def test_x_equiv_5_robot_is_killed_at_frame_125():
    # The original's seed 2 individual #1: a single 0.2 x 0.8 box, f = 5.0, PS kill frame 125.
    env = gym.make(ENV_ID, body=single_module_body())
    ev = rollout(env, None, ProgressRate(0.04), 4800)
    assert ev.steps == 125 and ev.outcome == "stopped"
    assert ev.fitness == pytest.approx(5.0, abs=1e-4)


def test_render_rgb_array():
    env = gym.make(ENV_ID, render_mode="rgb_array", render_size=(160, 90))
    env.reset()
    frame = env.render()
    assert frame.shape == (90, 160, 3) and frame.dtype == np.uint8
    assert len(np.unique(frame.reshape(-1, 3), axis=0)) > 3  # sky, ground and modules


def test_vectorised_servo_is_bit_identical_to_scalar():
    body = random_body(np.random.default_rng(21), 12)
    curves = []
    for threshold in (10**6, 1):
        env = Modular2DEnv(body, "rough_seed4", mode="test", t_max=300)
        env.use_compiled = False  # the two Python loops (the compiled one: test_modular2d_servo)
        env.VECTOR_MIN_JOINTS = threshold
        curves.append(rollout(env, None, None, 300).curve)
        assert env._vec == (threshold == 1)
    assert np.array_equal(curves[0], curves[1])


def test_body_without_oscillators_has_idle_joints():
    box = ModuleParams("rect", width=0.5, height=0.5, angle=math.pi / 2)
    spec = BodySpec((Node(box), Node(box, parent=0, site="top", oscillator=3)), ())
    ev = rollout(Modular2DEnv(spec, "flat"), None, None, 200)
    assert ev.outcome == "completed" and ev.fitness == pytest.approx(5.0, abs=1e-3)


def test_reusing_the_ground_across_resets_changes_no_trajectory():
    """The ground is built once per env and moved into each episode's fresh space; a sequence
    of evaluations gives bit-identical curves to rebuilding it every reset, also after close()."""
    rng = np.random.default_rng(11)
    bodies = [random_body(rng, n) for n in (1, 4, 9, 3)]
    curves = {}
    for reuse in (True, False):
        env = Modular2DEnv(bodies[0])
        env.reuse_ground = reuse
        out = []
        for k, b in enumerate(bodies + bodies):
            env.set_body(b)
            out.append(rollout(env, None, None, 300).curve)
            if k == 3:
                env.close()  # the ground must survive its space being dropped
        curves[reuse] = out
    assert all(np.array_equal(a, b) for a, b in zip(curves[True], curves[False], strict=True))
    env = Modular2DEnv(bodies[1])
    env.reset()
    static = env._static
    env.reset()
    assert env._static is static and static.space is env.space  # built once, moved
    # in Chipmunk's space (the moves bypass pymunk's registry): every ground and body shape
    held = env.space._space
    shapes = [*(s._shape for s in static.shapes), *env.built.shapes]
    assert all(_cp.cpShapeGetSpace(s) == held for s in shapes)
    assert _cp.cpBodyGetSpace(static.body._body) == held


def test_a_creature_freed_after_the_builders_globals_are_gone_frees_without_error(monkeypatch):
    """At interpreter exit a creature still alive can be freed after the builder module's
    globals are cleared (a benchmark cell with a daemon thread ended on hundreds of "Exception
    ignored ... cpShapeGetSpace" lines): freeing its raw shapes and joints must look nothing up
    in the module. Here the globals are cleared by hand, and the creature dropped."""
    from gesp_evo.environments.modular2d import builder

    env = Modular2DEnv(random_body(np.random.default_rng(3), 8))
    env.reset(seed=0)
    env.step(np.zeros(env.action_space.shape, dtype=np.float32))
    errors: list[str] = []
    monkeypatch.setattr(sys, "unraisablehook", lambda u: errors.append(repr(u.exc_value)))
    monkeypatch.setattr(builder, "_cp", None)
    monkeypatch.setattr(builder, "_ffi", None)
    del env
    gc.collect()
    assert errors == []
