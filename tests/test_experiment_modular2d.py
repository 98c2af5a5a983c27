"""End to end: evolving 2D creatures through configs, stores and the report."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from gesp_evo.cli import main
from gesp_evo.experiment.config import load_experiment
from gesp_evo.experiment.runner import run_experiment
from gesp_evo.experiment.store import Store

ROOT = Path(__file__).resolve().parents[1]
CONFIGS = sorted((ROOT / "configs" / "modular2d").glob("*.yaml"))


@pytest.mark.parametrize("path", CONFIGS, ids=[p.stem for p in CONFIGS])
def test_every_shipped_2d_config_validates(path):
    cfg, _ = load_experiment(path)
    assert cfg.task.type == "modular2d" and cfg.task.t_max == 4800


def small_run(tmp_path: Path, name: str, stopper: dict, **over) -> Store:
    cfg, raw = load_experiment(ROOT / "configs" / "modular2d" / "lsystem_standard.yaml", {
        "stopper": stopper, "learner.population": 6, "budget.steps": 20000,
        "task.reeval_t_max": 600, **over,
    })
    run_experiment(cfg, raw, tmp_path / name, progress=False)
    return Store.open(tmp_path / name)


@pytest.mark.slow
def test_problem_specific_and_gesp_stops_are_recorded_as_specified(tmp_path):
    ps = small_run(tmp_path, "ps", {"type": "progress_rate", "rate": 0.04})
    ev = ps.evaluations()
    stopped = ev["outcome"] == "stopped"
    assert stopped.all() or (ev["outcome"] != "completed").all()
    assert ev["eligible"][stopped].all()  # the wall of death defines the task: eligible
    assert ps.reevaluations("generation_best")  # each generation's best, no stopping
    assert all(r["steps"] == 600 for r in ps.reevaluations("generation_best")
               if r["outcome"] == "completed")
    gesp = small_run(tmp_path, "gesp", {"type": "gesp", "t_grace": 130, "rule": "paper"})
    ev = gesp.evaluations()
    stopped = ev["outcome"] == "stopped"
    assert stopped.any() and not ev["eligible"][stopped].any()
    assert (ev["steps"][stopped] > 130).all()
    refs = gesp.references()
    assert refs and all(len(c) == 4800 for _, _, c in refs)


def test_same_seed_same_2d_run_with_two_workers(tmp_path):
    a = small_run(tmp_path, "a", {"type": "gesp", "t_grace": 130, "rule": "paper"}, **{"budget.steps": 12000})
    b = small_run(tmp_path, "b", {"type": "gesp", "t_grace": 130, "rule": "paper"},
                  **{"budget.steps": 12000, "executor.type": "process", "executor.workers": 2})
    ea, eb = a.evaluations(), b.evaluations()
    for col in ("fitness", "steps", "outcome"):
        assert np.array_equal(ea[col], eb[col]), col


@pytest.mark.parametrize("suffix", [".gif", ".mp4"])
def test_replay_writes_an_animation_and_a_snapshot_of_a_stored_best(tmp_path, suffix):
    small_run(tmp_path, "run", {"type": "never"}, **{"budget.steps": 5000})
    out, png = tmp_path / f"best{suffix}", tmp_path / "best.png"
    assert main(["replay", str(tmp_path / "run"), "--out", str(out), "--frames", "40",
                 "--snapshot", str(png)]) == 0
    assert out.stat().st_size > 1000 and png.read_bytes()[:4] == b"\x89PNG"


def test_replay_errors_are_one_line(tmp_path, capsys):
    assert main(["replay", str(tmp_path / "missing.json")]) == 2
    assert "not found" in capsys.readouterr().err
    bad = tmp_path / "bad.json"
    bad.write_text('{"nodes": [{"module": {"kind": "hexagon"}}]}')
    assert main(["replay", str(bad)]) == 2
    assert "kind" in capsys.readouterr().err


def test_a_run_at_a_budget_is_the_first_part_of_a_run_at_a_larger_one(tmp_path):
    """The step budget is checked only between generations and nothing else reads it, so a run
    at budget B is exactly the prefix of the same run at 2B (``benchmarks/lsystem_gesp.py``
    reads its 2 M-frame table off the 4 M-frame runs of ``--paper`` on this ground)."""
    gesp = {"type": "gesp", "t_grace": 130, "rule": "paper"}
    short = small_run(tmp_path, "short", gesp, **{"budget.steps": 8000})
    long = small_run(tmp_path, "long", gesp, **{"budget.steps": 16000})
    es, el = short.evaluations(), long.evaluations()
    n = len(es["fitness"])
    assert len(el["fitness"]) > n and es["cum_steps"][-1] >= 8000
    for col in ("fitness", "steps", "outcome", "generation", "cum_steps"):
        assert np.array_equal(es[col], el[col][:n]), col
    gens = set(es["generation"].tolist())
    keep = [r for r in long.reevaluations("generation_best") if r["generation"] in gens]
    assert [r["fitness"] for r in short.reevaluations("generation_best")] == [
        r["fitness"] for r in keep]
