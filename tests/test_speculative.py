"""Speculative parallel GESP: evaluations run against the reference as it stood when each was
dispatched, then are replayed in order against the sequential reference. The store must equal a
serial ``stopper_sync: 1`` run's, for the 2D world and the arena, on process and Ray workers."""

from __future__ import annotations

import sqlite3
from pathlib import Path

import numpy as np
import pytest

from gesp_evo.errors import ConfigError
from gesp_evo.evaluation import Evaluation
from gesp_evo.experiment.config import load_experiment
from gesp_evo.experiment.runner import run_experiment
from gesp_evo.experiment.speculative import check_replayable, replay
from gesp_evo.stopping import GESP, AnyOf, ProgressRate, Stopper
from tests.requirements import require_module

ROOT = Path(__file__).resolve().parents[1]
CASES = {
    "modular2d": (ROOT / "configs" / "modular2d" / "lsystem_gesp.yaml",
                  {"budget.steps": 20000, "reevaluate.each_generation": False}),
    "arena": (ROOT / "configs" / "arena" / "obstacles_nipes_gesp.yaml",
              {"budget.steps": 1500, "task.t_max": 100}),
}


def tables(db: Path) -> dict[str, list[tuple]]:
    conn = sqlite3.connect(db)
    try:
        return {
            "evaluations": conn.execute(
                "SELECT generation, idx, fitness, steps, cum_steps, outcome, stopped_by, eligible,"
                " genome_id, curve FROM evaluations ORDER BY id").fetchall(),
            "genomes": conn.execute("SELECT * FROM genomes ORDER BY id").fetchall(),
            "best": conn.execute("SELECT * FROM best ORDER BY rowid").fetchall(),
            "reference": conn.execute("SELECT * FROM reference ORDER BY rowid").fetchall(),
            "reevaluations": conn.execute(
                "SELECT generation, kind, episode, fitness, steps, outcome FROM reevaluations"
                " ORDER BY rowid").fetchall(),
        }
    finally:
        conn.close()


def meta(db: Path, key: str):
    import json

    conn = sqlite3.connect(db)
    try:
        row = conn.execute("SELECT value FROM meta WHERE key = ?", (key,)).fetchone()
    finally:
        conn.close()
    return None if row is None else json.loads(row[0])


@pytest.mark.xdist_group("ray")  # one Ray instance per pytest-xdist worker: start one
@pytest.mark.parametrize("world", sorted(CASES))
def test_speculative_stores_equal_the_sequential_serial_store(tmp_path, world):
    path, over = CASES[world]
    over = {**over, "output.keep_curves": True}
    runs = {"serial": {}, "process": {"executor.type": "process", "executor.workers": 2,
                                      "executor.speculative": True}}
    require_module("ray", extra="ray")
    runs["ray"] = {"executor.type": "ray", "executor.workers": 2, "executor.speculative": True}
    out = {}
    summaries = {}
    for name, extra in runs.items():
        cfg, raw = load_experiment(path, {**over, **extra})
        summaries[name] = run_experiment(cfg, raw, tmp_path / name, progress=False)
        out[name] = tables(tmp_path / name / "run.db")
    assert out["serial"]["evaluations"]
    assert out["process"] == out["serial"]
    assert out["ray"] == out["serial"]
    spec = meta(tmp_path / "process" / "run.db", "speculation")
    assert spec["cuts"] >= 1 and spec["speculative_steps"] > 0
    assert summaries["process"].speculative_steps == spec["speculative_steps"]
    assert summaries["serial"].speculative_steps == 0
    if world == "modular2d":
        assert spec["reruns"] >= 1  # both replay cases happen
    # the report shows the extra steps apart from the ones the budget counts
    from gesp_evo.analysis.runs import load_runs
    from gesp_evo.analysis.summary import summarize_panel
    from gesp_evo.analysis.tables import markdown_table

    (run,) = load_runs([tmp_path / "process"])
    assert run.speculative_steps == spec["speculative_steps"]
    budget, rows = summarize_panel({"gesp": [run]})
    table = markdown_table("p", budget, rows, "gesp")
    counted = int(run.cum_steps[-1])
    assert (f"`gesp` {spec['speculative_steps']:,} steps beyond {counted:,} "
            f"({100 * spec['speculative_steps'] / counted:.1f} %)") in table
    (serial,) = load_runs([tmp_path / "serial"])
    assert "Speculative" not in markdown_table("p", *summarize_panel({"gesp": [serial]}), "gesp")


def _ev(curve: list[float], outcome: str, stopped_by: str | None = None,
        asked: int | None = None) -> Evaluation:
    c = np.asarray(curve, dtype=float)
    n = len(c)
    return Evaluation(float(c[-1]), n, outcome, stopped_by=stopped_by,
                      eligible=stopped_by != "gesp", curve=c,
                      extra={"asked": n if asked is None else asked, "descriptors": None})


def _gesp_with_reference(ref: list[float]) -> GESP:
    g = GESP(len(ref), 2, rule="paper")
    g.end(Evaluation(ref[-1], len(ref), "completed", curve=np.asarray(ref, dtype=float)))
    return g


def test_replay_cuts_keeps_and_asks_for_a_rerun_on_hand_made_curves():
    g = _gesp_with_reference([1, 2, 3, 4, 5, 6])
    # speculative run had no reference and completed; the sequential rule stops it at t = 3
    ev = _ev([0, 0, 0, 0, 0, 0], "completed", asked=5)
    cut = replay(ev, g)
    assert cut is not None and cut.steps == 3 and cut.outcome == "stopped"
    assert cut.stopped_by == "gesp" and not cut.eligible and list(cut.curve) == [0, 0, 0]
    # a curve the sequential reference never stops stands as it is
    keep = _ev([1, 2, 3, 4, 5, 7], "completed", asked=5)
    assert replay(keep, g) is keep
    # stopped by an older reference at t = 4, the sequential one would let it run: re-run
    older = _ev([1, 2, 3, 3.5], "stopped", "gesp")
    assert replay(older, _gesp_with_reference([0, 0, 0, 0, 0, 0])) is None
    # a task stopper's stop stands unless GESP would have stopped earlier
    task = _ev([1, 2, 3, 3.9], "stopped", "progress_rate")
    assert replay(task, AnyOf(ProgressRate(1.0), g)) is task
    early = _ev([0, 0, 0, 0], "stopped", "progress_rate")
    cut2 = replay(early, AnyOf(ProgressRate(1.0), g))
    assert cut2 is not None and cut2.steps == 3 and cut2.stopped_by == "gesp"


def test_a_stopper_that_learns_between_evaluations_is_refused():
    class Learning(Stopper):
        name = "learning"

        def end(self, evaluation):  # noqa: D102 - it learns, so replay cannot be exact
            pass

    with pytest.raises(ConfigError, match="learns between evaluations"):
        check_replayable(AnyOf(GESP(10, 2, rule="paper"), Learning()))
    check_replayable(AnyOf(GESP(10, 2, rule="paper"), ProgressRate(0.1)))


def test_speculative_needs_sequential_semantics():
    with pytest.raises(ConfigError, match="needs stopper_sync: 1"):
        load_experiment(CASES["modular2d"][0], {"stopper_sync": 4, "executor.speculative": True})


def test_each_worker_gets_one_queued_task_beyond_the_running_ones_never_more():
    """``workers + 1`` unfinished tasks at most (capped by ``window``): a worker that finishes
    takes the queued task at once, and no extra stale task is dispatched."""
    from concurrent.futures import Future

    from gesp_evo.experiment.speculative import Speculator

    pending: list[Future] = []
    peak = 0

    def submit(task: int) -> Future:
        nonlocal peak
        fut: Future = Future()
        pending.append(fut)
        peak = max(peak, sum(1 for f in pending if not f.done()))
        return fut

    def make(i: int, frozen: Stopper) -> int:
        return i

    import threading

    def finish_in_order(expected: int) -> None:
        """The "workers": wait until the speculator has filled what it may (or dispatched
        everything), then finish the oldest unfinished task, so the peak does not depend on
        thread timing; a speculator stuck below ``expected`` fails after the time-out."""
        for _ in range(40):
            for _wait in range(200):
                unfinished = sum(1 for f in pending if not f.done())
                if unfinished >= expected or (unfinished and len(pending) == 40):
                    break
                threading.Event().wait(0.001)
            f = next(f for f in pending if not f.done())
            f.set_result(Evaluation(1.0, 3, "completed", curve=np.ones(3),
                                    extra={"asked": 3, "descriptors": None}))

    for workers, window, expected in ((2, 16, 3), (3, 16, 4), (4, 2, 2)):
        pending.clear()
        peak = 0
        worker = threading.Thread(target=finish_in_order, args=(expected,))
        worker.start()
        got: list[int] = []
        Speculator(submit, window, workers).run(40, make, GESP(3, 1, rule="paper"),
                                                lambda i, ev, got=got: got.append(i))
        worker.join()
        assert got == list(range(40))
        assert peak == expected, (workers, window, peak)


def test_speculative_on_one_worker_is_the_plain_sequential_run(tmp_path):
    path, over = CASES["modular2d"]
    out = {}
    for name, extra in (("serial", {}), ("one", {"executor.type": "process",
                                                 "executor.workers": 1,
                                                 "executor.speculative": True})):
        cfg, raw = load_experiment(path, {**over, "budget.steps": 5000, "learner.population": 20,
                                          **extra})
        run_experiment(cfg, raw, tmp_path / name, progress=False)
        out[name] = tables(tmp_path / name / "run.db")
    assert out["one"] == out["serial"]
    assert meta(tmp_path / "one" / "run.db", "speculation") is None  # nothing speculated
