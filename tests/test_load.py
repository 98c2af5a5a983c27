"""``gesp_evo.analysis.load``: a suite's stores as tidy DataFrames whose totals are the stores'."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from gesp_evo.analysis import load
from gesp_evo.experiment.store import Store
from gesp_evo.experiment.suite import run_suite
from tests.requirements import require_module

pd = require_module("pandas", "analysis")
ROOT = Path(__file__).resolve().parents[1]
TINY = {"budget.steps": 1, "learner.population": 3, "task.t_max": 200, "task.reeval_t_max": 50}


@pytest.fixture(scope="module")
def quickstart(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("quickstart")
    run_suite(ROOT / "configs" / "suites" / "quickstart.yaml", out, jobs=1, overrides=TINY,
              progress=False)
    return out


def test_one_row_per_evaluation_with_the_suite_axes_as_columns(quickstart):
    frames = load(quickstart)
    ev = frames.evaluations
    assert list(ev.columns[:4]) == ["run", "seed", "encoding", "stopper"]
    assert frames.labels == ("encoding", "stopper")
    assert sorted(ev["encoding"].unique()) == ["cppn", "direct", "lsystem"]
    assert sorted(ev["stopper"].unique()) == ["gesp_simple", "problem_specific", "standard"]
    assert sorted(ev["seed"].unique()) == [2, 3]
    assert ev["run"].nunique() == 18
    dbs = sorted(quickstart.rglob("run.db"))
    assert len(dbs) == 18
    for db in dbs:
        store = Store.open(db)
        try:
            cols, name = store.evaluations(), store.meta()["name"]
        finally:
            store.close()
        mine = ev[ev["run"] == name]
        assert len(mine) == len(cols["fitness"]) == 3  # one generation of 3 creatures
        assert mine["steps"].sum() == cols["steps"].sum() == cols["cum_steps"][-1]
        np.testing.assert_array_equal(mine["fitness"].to_numpy(), cols["fitness"])
        assert mine["outcome"].tolist() == cols["outcome"].tolist()
    standard = ev[ev["stopper"] == "standard"]
    assert set(standard["outcome"]) <= {"completed", "terminated"}


def test_best_so_far_is_the_running_best_eligible_fitness(quickstart):
    frames = load(quickstart)
    for run, ev in frames.evaluations.groupby("run"):
        best = frames.best_so_far[frames.best_so_far["run"] == run]
        assert best["cum_steps"].tolist() == ev["cum_steps"].tolist()
        running = ev["fitness"].where(ev["eligible"]).cummax().ffill()  # pandas skips NaN
        np.testing.assert_array_equal(best["best"].to_numpy(), running.to_numpy())
    assert frames.bodies.empty and frames.inner.empty  # flat runs have no bodies


def test_a_nested_run_gives_bodies_and_inner_evaluations(tmp_path):
    from gesp_evo.experiment.config import load_experiment
    from gesp_evo.experiment.runner import run_experiment

    overrides = {"budget.generations": 1, "learner.mu": 2, "learner.lambda": 2,
                 "nested.budget.evaluations": 3, "nested.learner.popsize": 3, "task.t_max": 200,
                 "reevaluate.final_episodes": 0}
    cfg, raw = load_experiment(ROOT / "configs" / "nested" / "lsystem_gesp.yaml", overrides)
    run_experiment(cfg, raw, tmp_path / "nested", progress=False)
    frames = load([tmp_path / "nested"])
    assert len(frames.bodies) == len(frames.evaluations) == 2
    assert frames.bodies["inner_evaluations"].sum() == len(frames.inner)
    per_body = frames.inner.groupby(["body_generation", "body_idx"])["steps"].sum()
    by_body = frames.bodies.set_index(["generation", "idx"])["steps"]
    assert per_body.to_dict() == by_body.to_dict()  # a body's compute is its inner evaluations'


def test_no_store_is_a_one_line_error(tmp_path):
    from gesp_evo.errors import StoreError

    with pytest.raises(StoreError, match="no run stores"):
        load(tmp_path)
