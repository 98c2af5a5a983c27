"""The experiment platform end to end on classic control: a run's store, resume, the stopper's
sync, compare and its report. (The config's errors, the store and the executors have their own
files: test_config.py, test_store.py, test_executors.py.)"""

from __future__ import annotations

import numpy as np
import yaml

from gesp_evo.cli import main
from gesp_evo.experiment.config import load_experiment
from gesp_evo.experiment.runner import run_experiment
from gesp_evo.experiment.store import Store
from tests.classic_runs import small, table


def test_run_writes_a_store_with_stops_references_and_reevaluations(tmp_path, capsys):
    assert main(["run", str(small(tmp_path)), "--out", str(tmp_path / "run"), "--quiet"]) == 0
    assert "run.db" in capsys.readouterr().out
    s = Store.open(tmp_path / "run")
    ev = s.evaluations()
    assert ev["cum_steps"][-1] >= 6000
    assert np.array_equal(np.cumsum(ev["steps"]), ev["cum_steps"])
    stopped = ev["outcome"] == "stopped"
    assert stopped.any() and not ev["eligible"][stopped].any()
    assert all(ev["steps"][stopped] > 40)  # never at or before t_grace = 0.2 * 200
    assert len(s.references()) >= 1 and s.best_genome() is not None
    assert len(s.reevaluations("final")) == 2
    assert s.meta()["status"] == "done"
    s.close()


def test_resume_continues_identically(tmp_path):
    cfg_path = small(tmp_path)
    cfg, raw = load_experiment(cfg_path)
    run_experiment(cfg, raw, tmp_path / "full", progress=False)
    # a run cut after 3000 steps, then resumed with the full budget, matches the full run
    short, raw_s = load_experiment(cfg_path, {"budget.steps": 3000})
    run_experiment(short, raw_s, tmp_path / "cut", progress=False)
    run_experiment(cfg, raw, tmp_path / "cut", progress=False, resume=True)
    a, b = table(tmp_path / "full" / "run.db"), table(tmp_path / "cut" / "run.db")
    for col in ("fitness", "steps", "outcome"):
        assert np.array_equal(a[col], b[col]), col


def test_compare_and_report(tmp_path):
    suite = {
        "name": "tiny", "base": str(small(tmp_path)), "seeds": [0, 1],
        "axes": {"stopper": {"standard": {"stopper": {"type": "never"}},
                             "gesp": {"stopper": {"type": "gesp", "grace_fraction": 0.2, "rule": "paper"}}}},
        "set": {"budget.steps": 3000},
    }
    sp = tmp_path / "suite.yaml"
    sp.write_text(yaml.safe_dump(suite))
    assert main(["compare", str(sp), "--out", str(tmp_path / "cmp"), "--quiet"]) == 0
    md = (tmp_path / "cmp" / "report" / "report.md").read_text()
    assert "| standard | 2 |" in md and "| gesp | 2 |" in md
    assert (tmp_path / "cmp" / "report" / "attainment.png").stat().st_size > 10_000
    # re-running skips finished cells and gives the same report
    assert main(["compare", str(sp), "--out", str(tmp_path / "cmp"), "--quiet"]) == 0
    assert (tmp_path / "cmp" / "report" / "report.md").read_text() == md


def test_stopper_sync_sets_when_the_reference_may_change(tmp_path):
    cfg_path = small(tmp_path)
    stops_in_first_generation = {}
    for sync in (None, 1):
        cfg, raw = load_experiment(cfg_path, {"stopper_sync": sync, "budget.steps": 8000,
                                              "learner.popsize": 30})
        run_experiment(cfg, raw, tmp_path / f"sync{sync}", progress=False)
        ev = table(tmp_path / f"sync{sync}" / "run.db")
        first = ev["generation"] == 0
        stops_in_first_generation[sync] = int((ev["outcome"][first] == "stopped").sum())
    # a whole generation shares one frozen stopper: no reference exists during generation 0
    assert stops_in_first_generation[None] == 0
    assert stops_in_first_generation[1] > 0
