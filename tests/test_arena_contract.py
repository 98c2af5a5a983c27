"""Contract tests for the exploration arena: every shipped YAML builds, passes gymnasium's
checker and reports the documented info; shipped arenas resolve by name to the package data."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import gesp_evo.environments  # noqa: F401  (registers the envs)
from gesp_evo.environments.arena.env import ExploreArenaEnv
from gesp_evo.environments.arena.spec import load_arena, shipped_arenas, shipped_dir

REPO = Path(__file__).resolve().parent.parent
CONFIG_DIR = REPO / "gesp_evo" / "data" / "arenas"  # the one copy of each shipped arena
ARENA_FILES = sorted(CONFIG_DIR.glob("*.yaml"))


def test_arena_files_exist():
    names = {p.stem for p in ARENA_FILES}
    assert {"obstacles", "hard_race"} <= names
    assert len(names) >= 4


@pytest.mark.parametrize("path", ARENA_FILES, ids=lambda p: p.stem)
def test_check_env(path: Path):
    env = ExploreArenaEnv(path)
    try:
        check_env(env, skip_render_check=True)
    finally:
        env.close()


@pytest.mark.parametrize("path", ARENA_FILES, ids=lambda p: p.stem)
def test_gym_make_and_info(path: Path):
    env = gym.make("gesp_evo/ExploreArena-v0", arena=str(path))
    try:
        obs, info = env.reset(seed=0)
        assert obs.shape == (2,) and obs.dtype == np.float32
        assert info["objective"] == 0.0
        spec = env.unwrapped.arena
        total, f_prev = 0.0, 0.0
        for _ in range(5):
            obs, r, term, trunc, info = env.step(np.ones(4, dtype=np.float32))
            total += r
            assert info["objective"] >= f_prev
            f_prev = info["objective"]
        assert not term and not trunc
        assert info["cells"] == spec.grid ** 2
        assert info["objective"] == info["visited"] / info["cells"]
        assert abs(total - info["objective"]) < 1e-12
        d = info["descriptor"]
        assert d.shape == (spec.grid ** 2,) and d.dtype == np.float32
        assert int(d.sum()) == info["visited"] >= 1
        assert isinstance(info["moved"], bool) and info["displacement"] >= 0
    finally:
        env.close()


def test_episode_length_and_truncation():
    env = ExploreArenaEnv("obstacles", t_max=1.0)
    try:
        env.reset()
        assert env.max_steps == 10
        for t in range(1, 11):
            *_, trunc, info = env.step(np.zeros(4))
            assert trunc == (t == 10)
        assert info["time"] == pytest.approx(1.0)
    finally:
        env.close()


def test_shipped_names_resolve_to_the_package_data():
    assert shipped_dir().resolve() == CONFIG_DIR.resolve()
    assert shipped_arenas() == sorted(p.stem for p in ARENA_FILES)
    assert not (REPO / "configs" / "arenas").exists(), "a second copy of the shipped arenas"


def test_load_by_name_and_path_agree():
    by_name = load_arena("hard_race")
    by_path = load_arena(CONFIG_DIR / "hard_race.yaml")
    assert by_name.model_dump() == by_path.model_dump()
    assert by_name.start.x == -0.75 and by_name.start.y == -0.85
    assert len(load_arena("obstacles").walls) == 28  # 4 outer + 24 inner, as recovered


def test_paper_arena_geometry():
    """Outer walls' inner faces at +-0.985 m (the scene's), grid 8 on 2 m, 300 x 0.1 s steps."""
    for name in ("obstacles", "hard_race"):
        a = load_arena(name)
        assert (a.size, a.grid, a.t_max, a.control_dt) == (2.0, 8, 30.0, 0.1)
        assert a.max_steps == 300
        outer = [w for w in a.walls if w.thickness >= 0.02]
        assert len(outer) == 4
        for w in outer:
            c = max(abs(w.centre[0]), abs(w.centre[1]))
            assert c - w.thickness / 2 == pytest.approx(0.985)


def test_render_rgb_array():
    env = ExploreArenaEnv("pillars", render_mode="rgb_array", render_size=(64, 48))
    try:
        env.reset()
        frame = env.render()
        assert frame.shape == (48, 64, 3) and frame.dtype == np.uint8
        assert frame.std() > 0
    finally:
        env.close()
    made = gym.make("gesp_evo/ExploreArena-v0", arena="pillars", render_mode="rgb_array",
                    render_size=(64, 48))
    try:
        check_env(made.unwrapped)  # with its render checks
    finally:
        made.close()


def test_several_envs_in_one_process():
    a, b = ExploreArenaEnv("obstacles"), ExploreArenaEnv("hard_race")
    try:
        assert a.bullet_client._client != b.bullet_client._client
        a.reset(), b.reset()
        for _ in range(5):
            a.step(np.ones(4)), b.step(-np.ones(4))
        assert a.robot_pose()[0] > 0.05  # obstacles: start (0, 0) facing +x, drove forward
        assert b.robot_pose()[1] < -0.85  # hard_race: start facing +y, reversed
    finally:
        a.close()
        b.close()
    a.close()  # idempotent


@pytest.mark.parametrize("closed", [False, True])
def test_an_env_alive_at_interpreter_exit_ends_without_error(closed: bool):
    """An env still referenced while the interpreter tears its modules down (a benchmark cell's
    problem, held to the end) must not end the run on pybullet_utils' "Exception ignored in:
    BulletClient.__del__ ... TypeError": an open env is disconnected before the teardown, and a
    closed one is not disconnected twice."""
    code = ("import sys\n"
            "from gesp_evo.environments.arena.env import ExploreArenaEnv\n"
            "env = ExploreArenaEnv('obstacles')\n"
            "env.reset(seed=0)\n"
            f"{'env.close()' if closed else 'pass'}\n"
            # a module's names with one leading underscore are cleared first, and sys is
            # cleared after the other modules: the env is freed after pybullet is torn down
            "sys._keep = env\n")
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          timeout=120)
    assert done.returncode == 0, done.stderr
    assert "Exception ignored" not in done.stderr, done.stderr
