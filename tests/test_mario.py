"""The super mario testbed (the ``mario`` extra): the tile observation, Verma's objective, the
problem-specific stopper, and one NEAT generation of every Mario config through the platform.
Skipped, with the reason, when gymnasium-mariobros is absent; what a missing extra tells the
user is tested either way."""

from __future__ import annotations

import sys
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

from gesp_evo.environments.mario import ENEMY, MARIO, SOLID, tiles
from gesp_evo.errors import MissingExtraError
from gesp_evo.evaluation import rollout
from gesp_evo.experiment.config import GymTask, expand_suite, load_experiment, load_suite
from gesp_evo.experiment.problems import GymProblem
from gesp_evo.experiment.runner import run_experiment
from gesp_evo.experiment.store import Store
from gesp_evo.stopping import NoProgress
from tests.requirements import require_module

ROOT = Path(__file__).resolve().parents[1]
CONFIGS = sorted((ROOT / "configs" / "mario").glob("*.yaml"))
SUITE = ROOT / "configs" / "suites" / "mario_stoppers.yaml"
PAPER_LEVELS = {"1-4", "2-1", "4-1", "4-2", "5-1", "6-2", "6-4"}


def test_the_suite_is_the_papers_levels_and_stoppers():
    suite, base = load_suite(SUITE)
    cells = expand_suite(suite, base, str(SUITE))
    assert {c.task.env_kwargs["level"] for _, _, c, _ in cells} == PAPER_LEVELS
    stoppers = {(c.stopper.type, getattr(c.stopper, "t_grace", None),
                 getattr(c.stopper, "window", None)) for _, _, c, _ in cells}
    assert stoppers == {("never", None, None), ("no_progress", None, 50), ("gesp", 50, None)}
    assert all(c.learner.type == "neat" and c.task.t_max == 1000 for _, _, c, _ in cells)


def test_tiles_read_the_tile_map_enemies_and_mario_from_ram():
    ram = np.zeros(0x800, dtype=np.uint8)
    ram[0x071A], ram[0x071C] = 1, 32  # the screen's left edge is at level x = 288
    # level x 288 + 16 * 3 = 336: page 1, column 5; row 11 is the ground row
    ram[0x500 + 208 + 11 * 16 + 5] = 0x54
    ram[0x0F], ram[0x6E], ram[0x87], ram[0xCF] = 1, 1, 32 + 16 * 7, 32 + 16 * 10  # enemy 0
    ram[0x6D], ram[0x86], ram[0x03B8] = 1, 32 + 16 * 2, 32 + 16 * 9  # Mario's box: rows 9-10
    grid = tiles(ram).reshape(13, 16)
    assert grid[11, 3] == SOLID and grid[10, 7] == ENEMY and grid[10, 2] == MARIO
    assert (grid != 0).sum() == 3


def test_without_the_extra_the_task_says_how_to_install_it(monkeypatch):
    monkeypatch.setitem(sys.modules, "gymnasium_mariobros", None)  # import now fails
    with pytest.raises(MissingExtraError, match=r"pip install -e \"\.\[mario\]\""):
        GymProblem(GymTask(type="gym", env_id="gesp_evo/SuperMarioTiles-v0", t_max=10,
                           env_kwargs={"level": "1-1"}, policy={"type": "neat"}))


@pytest.fixture(scope="module")
def mario():
    require_module("gymnasium_mariobros", extra="mario")
    env = gym.make("gesp_evo/SuperMarioTiles-v0", level="1-1", actions="right_only",
                   disable_env_checker=True)
    yield env
    env.close()


def test_tiles_show_mario_on_the_ground_and_the_objective_is_distance_to_the_right(mario):
    obs, info = mario.reset(seed=0)
    grid = obs.reshape(13, 16)
    assert obs.shape == mario.observation_space.shape and set(np.unique(obs)) <= {0, 1, 2, 3}
    assert (grid == MARIO).sum() == 1 and (grid[-2:] == SOLID).all()  # 1-1 starts on the ground
    assert info["objective"] == 0.0
    x0 = info["x_pos"]
    enemies_seen = False
    for _ in range(120):  # hold "right + B": run
        obs, reward, terminated, truncated, info = mario.step(3)
        enemies_seen |= bool((obs == ENEMY).any())
        assert not truncated
        if terminated:
            break
    assert info["objective"] == info["x_pos"] - x0 > 100
    assert enemies_seen  # the first goomba comes on screen


def test_no_progress_stops_a_mario_that_stands_still_after_50_steps(mario):
    ev = rollout(mario, lambda obs: 0, NoProgress(50), 1000, seed=0)  # NOOP: Mario stands
    assert (ev.outcome, ev.steps, ev.fitness, ev.eligible) == ("stopped", 51, 0.0, True)


@pytest.mark.parametrize("path", CONFIGS, ids=[p.stem for p in CONFIGS])
def test_every_mario_config_runs_one_neat_generation(path, tmp_path, mario):
    cfg, raw = load_experiment(path, {"budget": {"generations": 1}, "task.t_max": 60,
                                      "learner.population": 4, "reevaluate.final_episodes": 1})
    summary = run_experiment(cfg, raw, tmp_path / "run", progress=False)
    assert summary.generations == 1 and summary.evaluations == 4
    store = Store.open(tmp_path / "run")
    try:
        ev = store.evaluations()
        assert len(store.reevaluations("final")) == 1 and store.best_genome() is not None
    finally:
        store.close()
    assert (ev["steps"] <= 60).all() and np.isfinite(ev["fitness"]).all()
    assert (ev["fitness"] >= 0).all()  # both of Verma's actions run right
