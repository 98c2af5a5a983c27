"""The body stoppers (no_gain, percentile, median, rungs) in nested runs, the inner step share
and the false-stop audit. Tiny budgets on the 2D world (about a second per run)."""

from __future__ import annotations

import sqlite3
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from gesp_evo.analysis.audit import false_stop_rate, wilson
from gesp_evo.experiment.config import load_experiment
from gesp_evo.experiment.nested import NestedLevel
from gesp_evo.experiment.runner import run_experiment
from gesp_evo.experiment.store import Store
from tests.body_stopper_runs import RULES, STOPPERS, TINY, bodies_of, run
from tests.cli_checks import assert_run_refused, edited
from tests.store_dumps import store_digest

ROOT = Path(__file__).resolve().parents[1]
TWO_LEVEL = ROOT / "configs" / "nested" / "lsystem_gesp_two_level.yaml"


def recompute(bodies: list[dict[str, Any]], decide: Any) -> list[int | None]:
    """The t each body should have been halted at (None: never), peers frozen per outer
    generation: every non-failed body of the generations before."""
    out: list[int | None] = []
    peers: list[np.ndarray] = []
    for g in sorted({b["generation"] for b in bodies}):
        mine = [b for b in bodies if b["generation"] == g]
        out += [decide(b["learning_curve"], list(peers)) for b in mine]
        peers += [b["learning_curve"] for b in mine if b["outcome"] != "failed"]
    return out


@pytest.mark.parametrize("name", sorted(STOPPERS))
def test_body_stopper_decisions_equal_an_independent_recomputation(tmp_path, name):
    db, _ = run(tmp_path, name, **{"nested.body_stopper": STOPPERS[name]})
    bodies = bodies_of(db)
    decisions = recompute(bodies, RULES[name])
    assert any(d is not None for d in decisions) and any(d is None for d in decisions)
    for b, d in zip(bodies, decisions, strict=True):
        if d is None:
            assert b["outcome"] != "stopped", (b["generation"], b["idx"])
        else:
            assert b["outcome"] == "stopped" and b["stopped_by"] == name, b
            assert b["inner_evaluations"] == len(b["learning_curve"]) == d
            assert b["eligible"] == (name == "no_gain")  # only no_gain's stops are eligible


@pytest.mark.parametrize("name", sorted(STOPPERS))
def test_serial_and_process_stores_are_identical_with_each_body_stopper(tmp_path, name):
    over = {"nested.body_stopper": STOPPERS[name], "nested.audit": {"every": 1},
            "task.t_max": 150, "stopper.t_grace": 15}
    cfg, raw = load_experiment(TWO_LEVEL, {**TINY, **over})
    serial, _ = run(tmp_path, "serial", **over)
    procs, _ = run(tmp_path, "process", raw_from=raw,
                   **over, **{"executor.type": "process", "executor.workers": 2})
    s = Store.open(serial)
    assert s.audits(), "the audit should have audited some halted body"
    s.close()
    assert store_digest(serial) == store_digest(procs)


def _results(db: Path) -> dict[str, list[tuple]]:
    conn = sqlite3.connect(db)
    try:
        return {t: conn.execute(f"SELECT * FROM {t} ORDER BY rowid").fetchall()
                for t in ("best", "reference", "inner_evaluations", "genomes")} | {
            "evaluations": conn.execute(
                "SELECT generation, idx, fitness, steps, cum_steps, outcome, stopped_by, eligible"
                " FROM evaluations ORDER BY id").fetchall()}
    finally:
        conn.close()


def test_the_audit_never_counts_in_the_budget_nor_changes_evolution(tmp_path):
    over = {"nested.body_stopper": {"type": "any_of", "stoppers": [
        {"type": "gesp", "grace_fraction": 0.34, "rule": "paper"}, {"type": "median", "startup": 1}]}}
    plain, s0 = run(tmp_path, "plain", **over)
    db, s1 = run(tmp_path, "audit", **over, **{"nested.audit": {"every": 2}})
    assert _results(plain) == _results(db)  # audited or not, evolution is the same run
    st = Store.open(db)
    audits, bodies, meta, ev = st.audits(), st.bodies(), st.meta(), st.evaluations()
    st.close()
    halted = [b for b in bodies if b["outcome"] == "stopped"]
    assert len(halted) >= 2 and len(audits) == len(halted) // 2  # every 2nd halted body
    assert [(a["generation"], a["idx"]) for a in audits] == [
        (b["generation"], b["idx"]) for b in halted[1::2]]
    assert s1.steps == s0.steps == int(ev["steps"].sum()) == meta["steps"]
    assert s1.audit_steps == meta["audit_steps"] == sum(a["steps"] for a in audits) > 0
    assert s0.audit_steps == 0 and "audit_steps" not in Store.open(plain).meta()
    by_key = {(b["generation"], b["idx"]): b for b in bodies}
    for a in audits:
        b = by_key[(a["generation"], a["idx"])]
        # re-run from the body's seeds without the body stopper: identical up to the halt
        assert a["halted_at"] == b["inner_evaluations"]
        assert np.array_equal(a["learning_curve"][: a["halted_at"]], b["learning_curve"])
        assert a["inner_evaluations"] == len(a["learning_curve"]) == 6 > a["halted_at"]
        assert a["outcome"] == "completed" and a["halted_fitness"] == b["fitness"]
        assert a["fitness"] == a["learning_curve"][-1] >= b["fitness"]


def test_a_halted_body_is_never_the_best_nor_a_reference(tmp_path):
    over = {"nested.body_stopper": {"type": "any_of", "stoppers": [
        {"type": "gesp", "grace_fraction": 0.34, "rule": "paper"}, {"type": "median", "startup": 1}]},
        "nested.audit": {"every": 1}, "budget.generations": 4}
    db, s = run(tmp_path, "a", **over)
    conn = sqlite3.connect(db)
    outcome = dict(conn.execute("SELECT id, outcome FROM evaluations"))
    best = [r[0] for r in conn.execute("SELECT evaluation_id FROM best")]
    refs = [r[0] for r in conn.execute("SELECT evaluation_id FROM reference")]
    conn.close()
    assert "stopped" in outcome.values() and best and refs
    assert all(outcome[i] != "stopped" for i in best + refs)
    st = Store.open(db)
    audits, bodies = st.audits(), st.bodies()
    st.close()
    usable = [b["fitness"] for b in bodies if b["eligible"] and b["outcome"] != "failed"]
    assert s.best_fitness == max(usable)  # the audits' finished fitness is never the best
    assert audits and all(b["outcome"] == "stopped" for b in bodies
                          if (b["generation"], b["idx"]) in {(a["generation"], a["idx"])
                                                             for a in audits})


def test_share_alone_ends_each_body_at_its_share_of_the_run_steps(tmp_path):
    over = {"nested.budget": {"share": 0.0003}, "budget.generations": 2,
            "nested.body_stopper": {"type": "median", "startup": 1}}
    cfg, _ = load_experiment(TWO_LEVEL, {**TINY, **over})
    assert cfg.nested is not None and cfg.nested.share_steps(cfg.budget.steps) == 3000
    assert NestedLevel(cfg).step_limit == 3000
    db, _ = run(tmp_path, "share", **over)
    st = Store.open(db)
    bodies, inner = st.bodies(), st.inner_evaluations()
    st.close()
    completed = [b for b in bodies if b["outcome"] == "completed"]
    assert completed and any(b["outcome"] == "stopped" for b in bodies)
    for b in completed:  # the inner evaluation that reached the share was the last one
        steps = inner["steps"][inner["body_id"] == b["evaluation_id"]]
        assert steps.sum() >= 3000 > steps[:-1].sum()
    # with evaluations too, whichever comes first: 6 evaluations end before 3000 steps here
    db2, _ = run(tmp_path, "both", **{**over, "nested.budget": {"share": 0.0003, "evaluations": 6}})
    assert max(b["inner_evaluations"] for b in bodies_of(db2)) == 6


def test_false_stop_rate_and_wilson_interval():
    lo, hi = wilson(3, 10)
    assert (round(lo, 4), round(hi, 4)) == (0.1078, 0.6032)
    assert wilson(0, 0) == (0.0, 1.0)
    audits = [{"best_known": 1.0, "fitness": 1.5}, {"best_known": 1.0, "fitness": 0.5},
              {"best_known": None, "fitness": 9.0}, {"best_known": 2.0, "fitness": 2.0}]
    s = false_stop_rate(audits)
    assert (s.n, s.false_stops, s.regret_max) == (3, 1, 0.5)
    assert s.rate == pytest.approx(1 / 3) and s.regret_mean == pytest.approx(0.5 / 3)
    m = false_stop_rate(audits, "minimize")  # lower is better: 0.5 < 1.0 is the false stop
    assert (m.n, m.false_stops, m.regret_max) == (3, 1, 0.5)
    assert "1/3 audited halted bodies" in s.line()


@pytest.mark.parametrize(
    "over, needle",
    [
        ({"nested.body_stopper": {"type": "percentile", "q": 0}},
         "nested.body_stopper: q must be in (0, 100), got 0"),
        ({"nested.body_stopper": {"type": "percentile", "q": 100}},
         "nested.body_stopper: q must be in (0, 100), got 100"),
        ({"nested.body_stopper": {"type": "rungs", "eta": 1}},
         "nested.body_stopper: eta must be an integer >= 2, got 1"),
        ({"nested.budget": {"share": 0}}, "nested.budget.share: Input should be greater than 0"),
        ({"nested.budget": {"share": 1.5}},
         "nested.budget.share: Input should be less than or equal to 1"),
        ({"nested.budget": {"share": 0.1}, "budget": {"generations": 2},
          "nested.body_stopper": {"type": "median"}},
         "nested.budget.share: a share of the run's step budget needs budget.steps"),
        ({"nested.body_stopper": None, "nested.audit": {"every": 2}},
         "nested: audit: audits bodies a body stopper halted, so it needs a body_stopper"),
        ({"nested.audit": {"every": 0}}, "nested.audit.every: Input should be greater than 0"),
        ({"stopper": {"type": "median"}}, "stopper: median is a body stopper"),
        ({"nested.budget": {"share": 0.1}},  # the shipped body stopper is gesp
         "nested: body_stopper: two-level stopping needs budget.evaluations for gesp"),
    ],
)
def test_bad_body_stopper_input_is_one_line_exit_2_and_writes_nothing(tmp_path, over, needle):
    assert_run_refused(edited(TWO_LEVEL, over), tmp_path, needle)


@pytest.mark.parametrize("every", [1, 2])
def test_a_resumed_run_continues_the_audit_as_the_uninterrupted_run_does(tmp_path, every):
    over = {"nested.body_stopper": {"type": "median", "startup": 1},
            "nested.audit": {"every": every}, "budget.generations": 4}
    full, s_full = run(tmp_path, "full", **over)
    run(tmp_path, "cut", **{**over, "budget.generations": 2})
    cfg, raw = load_experiment(TWO_LEVEL, {**TINY, **over})
    s_cut = run_experiment(cfg, raw, tmp_path / "cut", progress=False, resume=True)

    def audits(db: Path) -> list[tuple]:
        st = Store.open(db)
        try:
            return [tuple(np.asarray(v).tolist() if k == "learning_curve" else v
                          for k, v in a.items()) for a in st.audits()]
        finally:
            st.close()

    cut = tmp_path / "cut" / "run.db"
    assert len(audits(full)) >= 2 and audits(cut) == audits(full)
    assert _results(cut) == _results(full)
    assert s_cut.audit_steps == s_full.audit_steps == Store.open(cut).meta()["audit_steps"]


def test_gesp_evo_run_prints_the_false_stop_rate_of_a_nested_run_with_an_audit(tmp_path, capsys):
    from gesp_evo.cli import main

    sets = [f"{k}={v}" for k, v in TINY.items() if not isinstance(v, dict)]
    sets += ["nested.budget={evaluations: 6}", "nested.body_stopper={type: median, startup: 1}",
             "nested.audit={every: 1}"]
    assert main(["run", str(TWO_LEVEL), "--out", str(tmp_path / "r"), "--quiet",
                 *(x for s in sets for x in ("--set", s))]) == 0
    out = capsys.readouterr().out
    st = Store.open(tmp_path / "r")
    audits, meta = st.audits(), st.meta()
    st.close()
    expected = false_stop_rate(audits).line()
    assert audits and "audited halted bodies" in expected
    assert f"{expected}; {meta['audit_steps']} audit steps, not counted in the budget" in out
