"""The executors (gesp_evo/experiment/executors.py): every kind meets the Executor protocol, the
same seed writes the same store on every kind, Ray says how to install it when it is absent, and
a worker that dies mid-task is replaced and its task retried, then failed."""

from __future__ import annotations

import copy
import json
from typing import Any

import numpy as np
import pytest

from gesp_evo.experiment.config import load_experiment, validate_experiment
from gesp_evo.experiment.executors import WORKER_DIED
from gesp_evo.experiment.faults import ENV_VAR
from gesp_evo.experiment.runner import eval_seed, run_experiment
from tests.classic_runs import GYM, small, table
from tests.requirements import require_module
from tests.store_dumps import resolved_rows as dump


def test_every_executor_meets_the_executor_protocol():
    from gesp_evo.experiment.executors import Executor, make_executor

    for kind, workers in (("serial", 1), ("process", 2)):
        ex = make_executor(kind, workers)
        try:
            assert isinstance(ex, Executor), kind
        finally:
            ex.close()


def test_same_seed_same_store_across_executors(tmp_path):
    cfg_path = small(tmp_path)
    runs = []
    for name, over in [("a", {}), ("b", {}),
                       ("c", {"executor.type": "process", "executor.workers": 2})]:
        cfg, raw = load_experiment(cfg_path, over)
        run_experiment(cfg, raw, tmp_path / name, progress=False)
        runs.append(table(tmp_path / name / "run.db"))
    for other in runs[1:]:
        for col in ("fitness", "steps", "outcome", "eligible"):
            assert np.array_equal(runs[0][col], other[col]), col
    cfg, raw = load_experiment(cfg_path, {"seed": 1})
    run_experiment(cfg, raw, tmp_path / "d", progress=False)
    assert not np.array_equal(table(tmp_path / "d" / "run.db")["fitness"][:20],
                              runs[0]["fitness"][:20])


@pytest.mark.xdist_group("ray")  # one Ray instance per pytest-xdist worker: start one
def test_ray_executor_matches_serial_or_says_how_to_install(tmp_path):
    import importlib.util

    from gesp_evo.errors import MissingExtraError

    cfg_path = small(tmp_path)
    over = {"executor.type": "ray", "executor.workers": 2, "budget.steps": 2000}
    cfg, raw = load_experiment(cfg_path, over)
    if importlib.util.find_spec("ray") is None:
        with pytest.raises(MissingExtraError, match=r"pip install 'gesp-evo\[ray\]'"):
            run_experiment(cfg, raw, tmp_path / "ray", progress=False)
        assert not (tmp_path / "ray").exists()  # failed before writing anything
        return
    run_experiment(cfg, raw, tmp_path / "ray", progress=False)
    serial, raw_s = load_experiment(cfg_path, {"budget.steps": 2000})
    run_experiment(serial, raw_s, tmp_path / "serial", progress=False)
    a, b = table(tmp_path / "ray" / "run.db"), table(tmp_path / "serial" / "run.db")
    assert np.array_equal(a["fitness"], b["fitness"])


@pytest.mark.xdist_group("ray")  # one Ray instance per pytest-xdist worker: start one
@pytest.mark.parametrize("executor", ["process", "ray"])
def test_a_worker_killed_mid_task_is_replaced_and_the_task_retried_then_failed(executor, tmp_path,
                                                                               monkeypatch):
    if executor == "ray":
        ray = require_module("ray", extra="ray")
        ray.shutdown()  # Ray's workers take the environment of the ray.init that starts them
    data = copy.deepcopy(GYM)
    data["budget"] = {"generations": 3}
    data["reevaluate"] = {}
    cfg = validate_experiment(data, "test")
    run_experiment(cfg, data, tmp_path / "serial", progress=False)

    once = tmp_path / "once"
    once.mkdir()
    seed = data["seed"]
    monkeypatch.setenv(ENV_VAR, json.dumps({
        "kill_seeds": [eval_seed(seed, 1, 2)], "once_dir": str(once),  # dies once: retried
        "kill_always_seeds": [eval_seed(seed, 2, 3)],  # dies on its retry too: failed
    }))
    data["executor"] = {"type": executor, "workers": 2}
    cfg = validate_experiment(data, "test")
    try:
        run_experiment(cfg, data, tmp_path / executor, progress=False)
    finally:
        if executor == "ray":
            ray.shutdown()  # no later test inherits these workers and their fault spec
    assert (once / f"killed-{eval_seed(seed, 1, 2)}").exists()  # the worker did die

    a, b = dump(tmp_path / "serial" / "run.db"), dump(tmp_path / executor / "run.db")
    k = 2 * 6 + 3  # generation 2, index 3: the only difference
    assert b["evaluations"][k][5:9] == ("failed", None, 0, WORKER_DIED)
    assert b["evaluations"][:k] == a["evaluations"][:k]
    # the rest of generation 2 ran against the same frozen stopper: the same records (less
    # the cumulative steps the failure did not spend, and the generation's best genome, which
    # may sit on another row)
    def rest(rows: list[Any]) -> list[Any]:
        return [r[:4] + r[5:10] for r in rows[k + 1:]]

    assert rest(b["evaluations"]) == rest(a["evaluations"])
