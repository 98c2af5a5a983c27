"""Shadow runs and their offline replay: the replayed decisions must be the live ones.

For each world a shadow run is made at a tiny budget. The same candidates are then evaluated
live, in the simulator, under a real GESP driven by the library loop (a learner wrapper tells
the learner the no-stopping results, so it asks exactly the shadow run's candidates), and every
live decision (stop step, outcome, eligibility, fitness) must equal the replay's.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from gesp_evo.analysis import shadow as S
from gesp_evo.cli import main
from gesp_evo.evaluation import Evaluation
from gesp_evo.experiment.config import load_experiment, validate_experiment
from gesp_evo.experiment.loop import drive
from gesp_evo.experiment.problems import EvalTask, get_problem
from gesp_evo.experiment.registry import build_learner
from gesp_evo.experiment.runner import eval_seed, learner_rng, run_experiment
from gesp_evo.experiment.store import Store
from gesp_evo.stopping import STOPPED

ROOT = Path(__file__).resolve().parents[1]

WORLDS = {
    "gym": (ROOT / "configs/classic/pendulum_gesp.yaml",
            {"budget.steps": 6000, "reevaluate.final_episodes": 0, "stopper_sync": 2}),
    "modular2d": (ROOT / "configs/modular2d/lsystem_gesp_paper.yaml",
                  {"budget.steps": 25000, "learner.population": 12, "task.t_max": 1000,
                   "stopper.t_grace": 60, "reevaluate.each_generation": False}),
    "arena": (ROOT / "configs/arena/obstacles_nipes_gesp.yaml",
              {"budget.steps": 3000, "task.t_max": 100}),
}


def shadow_run(tmp_path: Path, world: str) -> Path:
    path, over = WORLDS[world]
    cfg, raw = load_experiment(path, {**over, "output.shadow": True})
    out = tmp_path / f"shadow_{world}"
    run_experiment(cfg, raw, out, progress=False)
    return out


class Following:
    """A learner that is told the no-stopping evaluation of each candidate, whatever the live
    stopper did, so its trajectory is the shadow run's."""

    def __init__(self, inner: Any, full: list[Evaluation]) -> None:
        self.inner, self.full = inner, full

    done = property(lambda self: self.inner.done)
    best = property(lambda self: self.inner.best)

    def ask(self) -> list[Any]:
        return self.inner.ask()

    def tell(self, candidates: Any, evaluations: Any) -> None:
        self.inner.tell(candidates, self.full[-len(evaluations):])

    def state_dict(self) -> dict[str, Any]:
        return self.inner.state_dict()

    def load_state_dict(self, state: dict[str, Any]) -> None:
        self.inner.load_state_dict(state)


def live_decisions(run_dir: Path, stopper_cfg: dict[str, Any]) -> tuple[list[Evaluation],
                                                                           list[Evaluation]]:
    """Every evaluation of the shadow run's candidates, live under ``stopper_cfg``, and live
    without stopping."""
    store = Store.open(run_dir)
    meta = store.meta()
    n = len(store.evaluations()["fitness"])
    store.close()
    cfg = validate_experiment(meta["raw_config"], "shadow")
    task = cfg.task.model_dump(by_alias=True)
    problem = get_problem(task, cfg.direction)
    learner = build_learner(cfg.learner, problem.n_params, learner_rng(cfg.seed), cfg.direction,
                            problem.genome_factory)
    stopper = S.build(stopper_cfg, problem.t_max, cfg.direction)
    live: list[Evaluation] = []
    full: list[Evaluation] = []

    def make_task(cand: Any, frozen: Any, g: int, i: int) -> EvalTask:
        return EvalTask(task, cfg.direction, cand, frozen, eval_seed(cfg.seed, g, i))

    def evaluate(tasks: list[EvalTask]) -> list[Evaluation]:
        out = []
        for t in tasks:
            out.append(t.run())
            t.stopper = None
            full.append(t.run())
        return out

    def on_generation(gen: Any) -> None:
        live.extend(gen.evaluations)

    drive(Following(learner, full), stopper, make_task, evaluate,
          exhausted=lambda: len(live) >= n, on_generation=on_generation, sync=cfg.stopper_sync)
    return live[:n], full[:n]


@pytest.mark.slow
@pytest.mark.parametrize("world,rule", [("gym", "paper"), ("modular2d", "paper"),
                                        ("modular2d", "simple"), ("arena", "simple")])
def test_shadow_replay_decides_as_a_live_gesp_on_the_same_evaluations(tmp_path, world, rule):
    run_dir = shadow_run(tmp_path, world)
    run = S.load_shadow(run_dir)
    gesp_cfg = S.gesp_config(0.2 if world != "modular2d" else 0.04, rule, run.stopper)
    replayed = S.replay(run, S.build(gesp_cfg, run.t_max, run.direction))
    live, full = live_decisions(run_dir, gesp_cfg)
    assert len(live) == len(replayed) == len(run.curves) > 10
    # the live no-stopping evaluations are the shadow run's: same candidates, same curves
    for k, ev in enumerate(full):
        assert ev.steps == run.steps[k] and ev.fitness == run.fitness[k]
        assert np.array_equal(ev.curve, run.curves[k])
    got = [(d.steps, d.outcome, d.eligible, d.fitness) for d in replayed]
    want = [(e.steps, e.outcome, e.eligible, e.fitness) for e in live]
    assert got == want
    assert sum(e.outcome == STOPPED for e in live) >= 2  # the comparison saw GESP at work


def synthetic(curves: list[list[float]], sync: int | None = 1) -> S.ShadowRun:
    return S.ShadowRun(
        path=Path("."), name="syn", seed=0, direction="maximize", t_max=4, sync=sync,
        task={"type": "gym", "env_id": "X"}, stopper={"type": "never"},
        generation=np.zeros(len(curves), dtype=np.int64),
        fitness=np.array([c[-1] for c in curves]), steps=np.array([len(c) for c in curves]),
        outcome=np.array(["completed"] * len(curves), dtype=object),
        eligible=np.ones(len(curves), dtype=bool),
        curves=[np.asarray(c, dtype=np.float64) for c in curves])


def test_proportions_follow_the_papers_definitions_on_hand_made_curves():
    # the second solution starts slowly and ends best: GESP (t_grace 1 step, paper rule) stops it
    run = synthetic([[1, 2, 3, 4], [0, 0, 0, 9], [2, 3, 4, 5]])
    gesp = S.build({"type": "gesp", "t_grace": 1, "rule": "paper"}, 4, "maximize")
    d = S.replay(run, gesp)
    assert [x.outcome for x in d] == ["completed", "stopped", "completed"]
    assert d[1].steps == 2 and not d[1].eligible
    p = S.proportions(run, d)
    assert not p.best_not_missed
    assert p.steps_computed == pytest.approx((4 + 2 + 4) / 12)
    # equal compute: the shadow run's first 10 steps hold evaluations 1 and 2 (best 9) > 5
    assert not p.improves
    # never stopping misses nothing and computes everything
    never = S.proportions(run, S.replay(run, S.build({"type": "never"}, 4, "maximize")))
    assert never.best_not_missed and never.steps_computed == 1.0 and never.improves


def test_a_frozen_chunk_keeps_the_old_reference_until_it_ends():
    # with the whole generation in one chunk no reference exists while it runs: nothing stops
    run = synthetic([[1, 2, 3, 4], [0, 0, 0, 9], [0, 0, 0, 0]], sync=None)
    d = S.replay(run, S.build({"type": "gesp", "t_grace": 1, "rule": "paper"}, 4, "maximize"))
    assert all(x.outcome == "completed" for x in d)
    d1 = S.replay(run, S.build({"type": "gesp", "t_grace": 1, "rule": "paper"}, 4, "maximize"), sync=1)
    assert [x.outcome for x in d1] == ["completed", "stopped", "stopped"]


def test_replaying_a_stopper_that_needs_step_info_is_refused():
    with pytest.raises(Exception, match="info"):
        S.build({"type": "no_movement"}, 10, "maximize")


def test_shadow_cli_writes_the_table_and_plot_and_refuses_an_ordinary_run(tmp_path, capsys):
    _gym_shadow_run(tmp_path, 3000)
    assert main(["shadow", str(tmp_path / "sh"), "--tgrace", "0,0.2,1.0", "--out",
                 str(tmp_path / "o"), "--stopper", "{type: threshold, bound: -1000}"]) == 0
    text = (tmp_path / "o" / "shadow.md").read_text()
    assert text.count("gesp paper") == 3 and text.count("gesp simple") == 3
    assert "threshold" in text
    # t_grace = 1.0 is Standard: nothing missed, every step computed
    line = next(x for x in text.splitlines() if "gesp paper t_grace=1 " in x)
    assert "| 1.00 | 1.000 | 1.00 | 0 % |" in line
    assert (tmp_path / "o" / "shadow.png").stat().st_size > 1000
    cfg2, raw2 = load_experiment(WORLDS["gym"][0], {**WORLDS["gym"][1], "budget.steps": 1000})
    run_experiment(cfg2, raw2, tmp_path / "plain", progress=False)
    assert main(["shadow", str(tmp_path / "plain")]) == 2
    assert "not a shadow run" in capsys.readouterr().err


def _gym_shadow_run(tmp_path: Path, steps: int) -> None:
    """A shadow run of the gym world at ``steps`` into ``tmp_path / "sh"``."""
    cfg, raw = load_experiment(WORLDS["gym"][0], {**WORLDS["gym"][1], "budget.steps": steps,
                                                  "output.shadow": True})
    run_experiment(cfg, raw, tmp_path / "sh", progress=False)


def test_a_shadow_run_stores_lossless_compressed_curves(tmp_path):
    _gym_shadow_run(tmp_path, 2000)
    store = Store.open(tmp_path / "sh")
    try:
        cols = store.evaluations()
        curves = store.full_curves()
        raw_bytes, packed = store.conn.execute(
            "SELECT SUM(LENGTH(CAST(curve AS BLOB))), COUNT(*) FROM full_curves").fetchone()
        meta = store.meta()
    finally:
        store.close()
    assert meta["shadow"] and meta["labels"] == {"stopper": "standard"}
    assert packed == len(curves) == len(cols["fitness"])
    assert all(c.dtype == np.float64 and len(c) == s for c, s in zip(curves, cols["steps"],
                                                                     strict=True))
    assert all(c[-1] == f for c, f in zip(curves, cols["fitness"], strict=True))
    assert set(cols["outcome"]) <= {"completed", "terminated"}  # it never stopped
    assert raw_bytes < 8 * int(cols["steps"].sum())  # compressed
    assert not math.isnan(float(cols["fitness"].max()))


def test_resume_drops_the_whole_curves_of_the_generations_it_reruns(tmp_path):
    _gym_shadow_run(tmp_path, 3000)
    store = Store.open(tmp_path / "sh")
    try:
        before = len(store.full_curves())
        store.truncate_after(0)
        n = len(store.evaluations()["fitness"])
        (kept,) = store.conn.execute("SELECT COUNT(*) FROM full_curves").fetchone()
    finally:
        store.close()
    assert 0 < n < before and kept == n
