"""The MuJoCo testbed (the ``mujoco`` extra): every config under configs/mujoco loads and runs two
CMA-ES generations at a tiny episode length, with the task's own unhealthy stop on or off as it
says; the suite is the paper's grid. Skipped, with the reason, when the extra is absent."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from gesp_evo.experiment.config import expand_suite, load_experiment, load_suite
from gesp_evo.experiment.problems import get_problem
from gesp_evo.experiment.runner import run_experiment
from gesp_evo.experiment.store import Store
from gesp_evo.stopping import resolve_grace
from tests.requirements import require_module

ROOT = Path(__file__).resolve().parents[1]
CONFIGS = sorted((ROOT / "configs" / "mujoco").glob("*.yaml"))
SUITE = ROOT / "configs" / "suites" / "mujoco_stoppers.yaml"
T_MAX = 60  # steps per episode in these tests (1000 in the configs)


def test_the_configs_cover_the_papers_six_tasks_and_variants():
    names = {p.stem for p in CONFIGS}
    tasks = ["half_cheetah", "inverted_double_pendulum", "swimmer", "ant", "hopper", "walker2d"]
    assert {t for t in tasks} | {f"{t}_gesp" for t in tasks} <= names
    unhealthy = ["ant", "hopper", "walker2d"]
    assert {f"{t}_no_unhealthy_stop{s}" for t in unhealthy for s in ("", "_gesp")} <= names
    assert len(names) == 18


def test_the_suite_is_nine_task_settings_times_two_stoppers_times_five_seeds():
    suite, base = load_suite(SUITE)
    cells = expand_suite(suite, base, str(SUITE))
    assert len(cells) == 9 * 2 * 5
    for name, labels, cfg, _ in cells:
        assert cfg.task.env_id.endswith("-v5") and cfg.task.t_max == 1000
        assert cfg.learner.type == "cmaes" and cfg.task.policy.type == "linear"
        kwargs = cfg.task.env_kwargs
        if labels["task"].split("_no_unhealthy_stop")[0] in ("ant", "hopper", "walker2d"):
            assert kwargs["terminate_when_unhealthy"] is ("no_unhealthy_stop" not in name)
        else:
            assert "terminate_when_unhealthy" not in kwargs
        if labels["stopper"] == "gesp":
            assert cfg.stopper.type == "gesp" and cfg.stopper.grace_fraction == 0.2
        else:
            assert cfg.stopper.type == "never"


@pytest.fixture(scope="module")
def mujoco():
    return require_module("mujoco", extra="mujoco")


@pytest.mark.parametrize("path", CONFIGS, ids=[p.stem for p in CONFIGS])
def test_every_mujoco_config_loads_and_runs_two_generations(path, tmp_path, mujoco):
    cfg, raw = load_experiment(path, {"budget": {"generations": 2}, "task.t_max": T_MAX,
                                      "reevaluate.final_episodes": 1})
    summary = run_experiment(cfg, raw, tmp_path / "run", progress=False)
    problem = get_problem(cfg.task.model_dump(by_alias=True), cfg.direction)
    popsize = 4 + int(3 * math.log(problem.n_params))  # pycma's default
    assert summary.generations == 2 and summary.evaluations == 2 * popsize
    env = problem.env.unwrapped
    for key, value in cfg.task.env_kwargs.items():
        assert getattr(env, f"_{key}") == value  # the config's kwargs reached the simulator
    store = Store.open(tmp_path / "run")
    try:
        ev = store.evaluations()
        assert store.meta()["status"] == "done" and len(store.reevaluations("final")) == 1
    finally:
        store.close()
    assert np.isfinite(ev["fitness"]).all() and (ev["steps"] <= T_MAX).all()
    terminated = ev["outcome"] == "terminated"
    if cfg.task.env_kwargs.get("terminate_when_unhealthy") is False or path.stem.startswith(
            ("half_cheetah", "swimmer")):
        assert not terminated.any()  # nothing but the step limit can end these episodes
    elif path.stem.startswith(("ant", "hopper", "walker2d", "inverted")):
        assert terminated.any()  # the task's own stop ends random policies early
    stopped = ev["outcome"] == "stopped"
    if cfg.stopper.type == "gesp":
        t_grace = resolve_grace(T_MAX, None, 0.2)
        assert not ev["eligible"][stopped].any() and (ev["steps"][stopped] > t_grace).all()
    else:
        assert not stopped.any()
