"""Nested morphology evolution: bodies outside, a learned controller inside, stopping at both
levels. Small budgets on the 2D world (a few seconds each)."""

from __future__ import annotations

import math
import signal
import sqlite3
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from gesp_evo.cli import main
from gesp_evo.experiment import loop
from gesp_evo.experiment.config import load_experiment
from gesp_evo.experiment.runner import run_experiment
from gesp_evo.experiment.store import Store
from tests.cli_checks import assert_run_refused, edited
from tests.nested_runs import run, tiny
from tests.requirements import require_module
from tests.store_dumps import result_rows as dump

ROOT = Path(__file__).resolve().parents[1]
TWO_LEVEL = ROOT / "configs" / "nested" / "lsystem_gesp_two_level.yaml"


def test_the_inner_loop_and_the_flat_experiment_are_the_same_function(tmp_path, monkeypatch):
    seen: list[str] = []
    real = loop.run_generation

    def spy(learner, *args, **kwargs):
        seen.append(type(learner).__name__)
        return real(learner, *args, **kwargs)

    monkeypatch.setattr(loop, "run_generation", spy)
    run(tmp_path, "nested")
    assert "MuPlusLambda" in seen and "CMAES" in seen  # outer bodies, inner controllers
    seen.clear()
    flat = ROOT / "configs" / "classic" / "pendulum_gesp.yaml"
    cfg, raw = load_experiment(flat, {"budget.steps": 2000})
    run_experiment(cfg, raw, tmp_path / "flat", progress=False)
    assert seen and set(seen) == {"CMAES"}


def test_bodies_record_whole_inner_runs_and_a_stopped_body_is_never_best(tmp_path):
    db = run(tmp_path, "a")
    s = Store.open(db)
    bodies, ev, inner = s.bodies(), s.evaluations(), s.inner_evaluations()
    best = s.best_genome()
    s.close()
    assert len(bodies) == len(ev["fitness"]) == 2 + 4  # mu initial bodies, then lambda
    for b in bodies:
        mine = inner["body_id"] == b["evaluation_id"]
        assert mine.sum() == b["inner_evaluations"] == len(b["learning_curve"])
        assert inner["steps"][mine].sum() == b["steps"]  # compute = every inner evaluation
        # the learning curve is the best eligible inner fitness so far
        ok = inner["eligible"][mine].astype(bool) & (inner["outcome"][mine] != "failed")
        f = np.where(ok, inner["fitness"][mine], -np.inf)
        assert np.array_equal(np.maximum.accumulate(f), b["learning_curve"])
        if b["outcome"] == "completed":
            assert b["inner_evaluations"] == 6
    stopped = [b for b in bodies if b["outcome"] == "stopped"]
    assert stopped, "the two-level stopper should halt some body at this budget"
    assert not any(b["eligible"] for b in stopped)
    eligible = [b["fitness"] for b in bodies if b["eligible"]]
    assert best is not None and best[0] == max(eligible)
    assert "controller" in best[1]  # the best body is stored with its learned controller


def _recompute_two_level(bodies: list[dict], grace: int, t_max: int) -> list[int | None]:
    """An independent GESP (paper rule, Modification 1) over learning curves: the step at
    which each body should have been stopped (None: never). The reference is frozen for a
    whole outer generation and updated afterwards in order."""
    ref: np.ndarray | None = None
    ref_final = -math.inf
    decisions: list[int | None] = []
    by_gen: dict[int, list[dict]] = {}
    for b in bodies:
        by_gen.setdefault(b["generation"], []).append(b)
    for g in sorted(by_gen):
        frozen = ref
        for b in by_gen[g]:
            c = np.concatenate([[0.0], b["learning_curve"]])
            stop = None
            if frozen is not None:
                for t in range(grace + 1, len(c)):
                    if max(c[t], c[t - grace]) < min(frozen[t], frozen[t - grace]):
                        stop = t
                        break
            decisions.append(stop)
        for b, stop in zip(by_gen[g], decisions[-len(by_gen[g]):], strict=True):
            c = b["learning_curve"]
            if stop is None and b["outcome"] != "failed" and c[-1] > ref_final:
                held = np.concatenate([[c[0]], c, np.full(t_max - len(c), c[-1])])
                ref, ref_final = held, c[-1]
    return decisions


def test_two_level_gesp_decisions_equal_an_independent_recomputation(tmp_path):
    db = run(tmp_path, "a", **{"budget.generations": 4})
    s = Store.open(db)
    bodies = s.bodies()
    s.close()
    grace = round(0.34 * 6)
    decisions = _recompute_two_level(bodies, grace, 6)
    assert any(d is not None for d in decisions) and any(d is None for d in decisions)
    for b, d in zip(bodies, decisions, strict=True):
        if d is None:
            assert b["outcome"] != "stopped", b
        else:
            assert b["outcome"] == "stopped" and b["inner_evaluations"] == d, (b, d)


@pytest.mark.xdist_group("ray")  # one Ray instance per pytest-xdist worker: start one
def test_same_store_for_serial_process_and_ray(tmp_path):
    require_module("ray", extra="ray")
    short = {"task.t_max": 200, "stopper.t_grace": 20, "nested.budget.evaluations": 4}
    serial = dump(run(tmp_path, "serial", **short))
    procs = dump(run(tmp_path, "process", **short,
                     **{"executor.type": "process", "executor.workers": 2}))
    ray = dump(run(tmp_path, "ray", **short, **{"executor.type": "ray", "executor.workers": 2}))
    assert serial["bodies"] and serial["inner"]
    assert serial == procs
    assert serial == ray


@pytest.mark.slow
def test_sigkill_during_an_outer_generation_then_resume_gives_the_uninterrupted_store(tmp_path):
    # generations of 6 bodies: a kill lands while some of them are staged and others are not
    over = tiny(**{"budget.generations": 3, "learner.mu": 6, "learner.lambda": 6})
    cfg, raw = load_experiment(TWO_LEVEL, over)
    run_experiment(cfg, raw, tmp_path / "full", progress=False)
    args = [sys.executable, "-m", "gesp_evo.cli", "run", str(TWO_LEVEL), "--out",
            str(tmp_path / "cut"), "--quiet"]
    for k, v in over.items():
        args += ["--set", f"{k}={v}"]
    db = tmp_path / "cut" / "run.db"
    for target in (0, 1):  # inside the first generation (no checkpoint yet), then a later one
        if target == 1:
            args = [sys.executable, "-m", "gesp_evo.cli", "resume", str(tmp_path / "cut"),
                    "--quiet"]
        log = open(tmp_path / f"stderr{target}.txt", "w")  # noqa: SIM115 - closed below
        proc = subprocess.Popen(args, stdout=subprocess.DEVNULL, stderr=log)
        deadline = time.monotonic() + 120
        killed = False
        while time.monotonic() < deadline and proc.poll() is None:
            if db.exists():
                try:
                    conn = sqlite3.connect(db, timeout=0.1)
                    n = conn.execute("SELECT COUNT(*) FROM staged_bodies WHERE generation = ?",
                                     (target,)).fetchone()[0]
                    conn.close()
                except sqlite3.Error:
                    n = 0
                if n >= 1:
                    proc.send_signal(signal.SIGKILL)
                    proc.wait()
                    killed = True
                    break
            time.sleep(0.01)
        log.close()
        assert killed, (f"the run ended before a body of generation {target} was staged: "
                        f"{(tmp_path / f'stderr{target}.txt').read_text()[-2000:]}")
    conn = sqlite3.connect(db)
    assert conn.execute("SELECT COUNT(*) FROM staged_bodies").fetchone()[0] >= 1
    conn.close()
    assert main(["resume", str(tmp_path / "cut"), "--quiet"]) == 0
    assert dump(db) == dump(tmp_path / "full" / "run.db")
    assert dump(db)["staged"] == []


@pytest.mark.parametrize(
    "over, needle",
    [
        ({"nested.budget.evaluations": 0}, "nested.budget.evaluations: Input should be greater than 0"),
        ({"nested.budget.evaluations": -3}, "nested.budget.evaluations: Input should be greater than 0"),
        ({"learner.mu": 8, "learner.lambda": 4},
         "learner: the population (lambda=4) is smaller than the parent count (mu=8)"),
        ({"task.genome.type": "nosuch"}, "task.genome.type: unknown encoding 'nosuch'"),
        ({"nested.budget": {"steps": 50000}},
         "nested: body_stopper: two-level stopping needs budget.evaluations"),
    ],
)
def test_bad_nested_config_is_one_line_exit_2_and_writes_nothing(tmp_path, over, needle):
    assert_run_refused(edited(TWO_LEVEL, over), tmp_path, needle)


def test_report_on_a_nested_run_shows_the_nested_panels(tmp_path):
    db = run(tmp_path, "a", **{"nested.retrain": {"best": 1, "evaluations": 3}})
    s = Store.open(db)
    retrain = s.retrain()
    s.close()
    assert len(retrain) == 1 and retrain[0]["inner_evaluations"] == 3
    assert main(["report", str(db.parent), "--out", str(tmp_path / "rep")]) == 0
    md = (tmp_path / "rep" / "report.md").read_text()
    assert "bodies / M steps" in md and "learning curves" in md and "phase 1 -> phase 2" in md
    assert list((tmp_path / "rep").glob("learning_curves_*.png"))
    assert list((tmp_path / "rep").glob("best_*.gif"))
    page = (tmp_path / "rep" / "report.html").read_text()  # the nested panels are on the page
    assert '<img alt="learning curves" src="data:image/png;base64,' in page
    assert '<img alt="best body" src="data:image/gif;base64,' in page


def test_inheritance_maps_joints_by_their_path_from_the_root():
    from gesp_evo.controllers.modular2d import controller_space, inherit_controller
    from gesp_evo.environments.modular2d.body import BodySpec, ModuleParams, Node, Oscillator

    m = ModuleParams()
    parent = BodySpec((Node(m), Node(m, 0, "left"), Node(m, 1, "top")), (Oscillator(),) * 3)
    child = BodySpec((Node(m), Node(m, 0, "right"), Node(m, 0, "left"), Node(m, 2, "top")),
                     (Oscillator(),) * 4)
    ps, cs = controller_space(parent), controller_space(child)
    px = np.arange(ps.size, dtype=float) / 10
    x = inherit_controller(ps, px, cs).reshape(-1, 4)
    assert np.array_equal(x[0], np.zeros(4))  # ("right",) is new
    assert np.array_equal(x[1], px[0:4])  # ("left",)
    assert np.array_equal(x[2], px[4:8])  # ("left", "top")


def test_inherit_init_starts_a_child_body_from_its_parents_controller(tmp_path):
    db = run(tmp_path, "inh", **{"nested.init": "inherit"})
    s = Store.open(db)
    bodies = s.bodies()
    s.close()
    assert len(bodies) == 6 and all(b["controller"] is not None or b["outcome"] == "failed"
                                    for b in bodies)


def test_a_halt_on_the_last_candidate_of_a_batch_still_ends_the_loop():
    from gesp_evo.evaluation import Evaluation
    from gesp_evo.experiment.loop import drive
    from gesp_evo.stopping import NeverStop

    class Counter:  # a minimal learner: batches of three numbers
        done = False
        best = None

        def __init__(self) -> None:
            self.told = 0
            self.pending: list[float] | None = None

        def ask(self) -> list[float]:
            if self.pending is None:
                self.pending = [float(self.told * 3 + i) for i in range(3)]
            return list(self.pending)

        def tell(self, candidates, evaluations) -> None:
            self.told += 1
            self.pending = None

        def state_dict(self) -> dict:
            return {}

        def load_state_dict(self, state) -> None:
            pass

    learner = Counter()
    seen: list[int] = []
    gens = drive(learner, NeverStop(), lambda c, s, g, i: c,
                 lambda tasks: (Evaluation(float(c), 1, "completed") for c in tasks),
                 exhausted=lambda: False, on_generation=lambda gen: seen.append(gen.index),
                 watch=lambda g, i, c, ev: c == 2.0)  # halt on the batch's last candidate
    assert gens == 1 and seen == [0] and learner.told == 1
