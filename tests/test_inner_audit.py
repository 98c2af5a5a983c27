"""The inner false-stop audit (``nested.inner_audit``): which stopped inner evaluations it
audits, what it records, and that it changes nothing else of a run. Tiny 2D nested runs
(``tests/body_stopper_runs.TINY``, about a second each)."""

from __future__ import annotations

import math
import shutil
import sqlite3
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from gesp_evo.analysis.audit import false_stop_rate
from gesp_evo.experiment import seeds
from gesp_evo.experiment.body_learning import audit_phase
from gesp_evo.experiment.config import load_experiment
from gesp_evo.experiment.store import Store
from tests.body_stopper_runs import TINY, TWO_LEVEL, run
from tests.cli_checks import assert_run_refused, edited
from tests.store_dumps import store_digest

#: no body stopper: every body of a generation learns its whole inner budget
ALONE: dict[str, Any] = {"nested.body_stopper": None}


def _inner_rows(db: Path) -> dict[tuple[int, int], list[dict[str, Any]]]:
    """Per body ``(generation, idx)``, its inner evaluations in submission order."""
    with Store.open(db) as st:
        bodies, inner = st.bodies(), st.inner_evaluations()
    key = {b.evaluation_id: (b.generation, b.idx) for b in bodies}
    out: dict[tuple[int, int], list[dict[str, Any]]] = {}
    for j in range(len(inner.body_id)):
        out.setdefault(key[int(inner.body_id[j])], []).append(
            {c: inner[c][j] for c in ("inner_generation", "idx", "fitness", "steps", "outcome",
                                      "stopped_by", "eligible")})
    return out


def _expected(rows: dict[tuple[int, int], list[dict[str, Any]]], every: int
              ) -> list[tuple[Any, ...]]:
    """The audits the documented rule takes, recomputed from the stored inner evaluations:
    per body ``(g, i)``, its ``j``-th stopped evaluation in submission order when ``j`` plus the
    body's phase (the first state word of ``SeedSequence([g, i])``) is a multiple of ``every``,
    with the best usable inner fitness before it (the config's ``stopper_sync: 1`` ends each
    evaluation before the next begins)."""
    out = []
    for (g, i), evs in sorted(rows.items()):
        stopped, best = 0, None
        phase = int(np.random.SeedSequence([g, i]).generate_state(1)[0])
        for n, e in enumerate(evs, start=1):
            if e["outcome"] == "stopped" and not e["eligible"]:
                stopped += 1
                if (stopped + phase) % every == 0:
                    out.append((g, i, n, int(e["inner_generation"]), int(e["idx"]), e["stopped_by"],
                                int(e["steps"]), float(e["fitness"]), best))
            if e["eligible"] and e["outcome"] != "failed" and math.isfinite(e["fitness"]):
                best = float(e["fitness"]) if best is None else max(best, float(e["fitness"]))
    return out


@pytest.mark.parametrize("every", [1, 3, 6])  # 6: more than a body's stops
def test_the_audit_takes_every_kth_stop_of_each_body_from_its_phase(tmp_path, every):
    db, _ = run(tmp_path, "a", **ALONE, **{"nested.inner_audit": {"every": every}})
    with Store.open(db) as st:
        audits = st.inner_audits()
    expected = _expected(_inner_rows(db), every)
    assert len(expected) >= 3
    assert [(a.generation, a.idx, a.evaluation, a.inner_generation, a.inner_idx, a.stopped_by,
             a.halted_at, a.halted_fitness, a.best_known) for a in audits] == expected
    for a in audits:  # run on to t_max = 300 without the stopper (TINY's t_grace is 30)
        assert (a.steps, a.outcome, a.setting) == (300, "completed", 30.0)
        assert a.halted_at < a.steps


def test_the_phases_spread_over_every_value_from_the_first_generations():
    """With ``every`` above a body's stops, a body is audited only if its phase is near
    ``every``: the phases of the first generations' bodies must cover the whole range (a phase
    of ``(g + i) % every`` stays below 10 for the first five generations of six bodies)."""
    every = 40
    first = [audit_phase(seeds.body_key(g, i), every) for g in range(5) for i in range(6)]
    assert max(first) >= every // 2 and min(first) < every // 2
    many = [audit_phase(seeds.body_key(g, i), 6) for g in range(100) for i in range(6)]
    assert all(70 <= many.count(k) <= 130 for k in range(6)), [many.count(k) for k in range(6)]


def test_a_tasks_own_stopper_is_not_audited(tmp_path):
    """Beside GESP, a no_progress stopper ends evaluations too: its stops are eligible (the task
    ends there), so only GESP's are audited."""
    stopper = {"type": "any_of", "stoppers": [{"type": "gesp", "t_grace": 30, "rule": "paper"},
                                              {"type": "no_progress", "window": 40}]}
    db, _ = run(tmp_path, "a", **ALONE, **{"stopper": stopper, "nested.inner_audit": {"every": 1}})
    rows = _inner_rows(db)
    by = [e["stopped_by"] for evs in rows.values() for e in evs if e["outcome"] == "stopped"]
    assert by.count("gesp") and by.count("no_progress"), by
    with Store.open(db) as st:
        audits = st.inner_audits()
    assert [(a.generation, a.idx, a.evaluation, a.stopped_by) for a in audits] == [
        x[:3] + (x[5],) for x in _expected(rows, 1)]
    assert {a.stopped_by for a in audits} == {"gesp"}


def test_an_audit_finishes_the_evaluation_exactly_as_an_unstopped_run_does(tmp_path):
    """Up to a body's first stop, its inner run is the same with the stopper or without it, so
    that stop's audit must give the unstopped run's fitness for the same evaluation (outer
    generation 0: the same bodies in both runs)."""
    # 5 bodies in generation 0, the same in both runs
    first = {**ALONE, "learner.mu": 5, "learner.lambda": 5, "budget.generations": 1}
    db, _ = run(tmp_path, "gesp", **first, **{"nested.inner_audit": {"every": 1}})
    never, _ = run(tmp_path, "never", **first, **{"stopper": {"type": "never"}})
    with Store.open(db) as st:
        firsts = {}
        for a in st.inner_audits():
            firsts.setdefault((a.generation, a.idx), a)
    plain = _inner_rows(never)
    checked = 0
    for (g, i), a in firsts.items():
        if g == 0:
            e = plain[(g, i)][a.evaluation - 1]
            assert (int(e["inner_generation"]), int(e["idx"])) == (a.inner_generation, a.inner_idx)
            assert (a.fitness, a.steps, a.outcome) == (e["fitness"], e["steps"], e["outcome"])
            checked += 1
    assert checked >= 3


def _without_audit(db: Path, out: Path) -> str:
    """The store's digest with the inner audit's own table and meta entries taken out (and
    the config as written, which names the audit)."""
    shutil.copy(db, out)
    conn = sqlite3.connect(out)
    with conn:
        conn.execute("DROP TABLE IF EXISTS inner_audits")
        conn.execute("DELETE FROM meta WHERE key IN ('inner_audits', 'inner_audit_steps',"
                     " 'raw_config')")
    conn.close()
    return store_digest(out)


def test_the_audit_never_counts_in_the_budget_nor_changes_the_run(tmp_path):
    over = {"nested.audit": {"every": 1}, "nested.body_stopper": {"type": "median", "startup": 1}}
    plain, s0 = run(tmp_path, "plain", **over)
    db, s1 = run(tmp_path, "audited", **over, **{"nested.inner_audit": {"every": 1}})
    assert _without_audit(db, tmp_path / "a.db") == _without_audit(plain, tmp_path / "b.db")
    with Store.open(db) as st:
        audits, meta = st.inner_audits(), st.meta()
    assert audits and s1.steps == s0.steps == meta["steps"]
    assert s1.audit_steps == s0.audit_steps  # the body audit's shadow runs audit nothing inside
    assert s1.inner_audit_steps == meta["inner_audit_steps"] == sum(a.steps for a in audits) > 0
    assert meta["inner_audits"] == len(audits) and s0.inner_audit_steps == 0
    assert "inner_audits" not in Store.open(plain).meta()


def test_serial_and_process_stores_are_identical_with_the_inner_audit(tmp_path):
    over = {"nested.inner_audit": {"every": 2}}
    _, raw = load_experiment(TWO_LEVEL, {**TINY, **over})
    serial, _ = run(tmp_path, "serial", **over)
    procs, _ = run(tmp_path, "procs", raw_from=raw, **over,
                   **{"executor.type": "process", "executor.workers": 2})
    with Store.open(serial) as st:
        assert st.inner_audits()
    assert store_digest(serial) == store_digest(procs)


def test_the_inner_false_stop_rate_reads_the_inner_audits(tmp_path):
    db, _ = run(tmp_path, "a", **ALONE, **{"nested.inner_audit": {"every": 1}})
    with Store.open(db) as st:
        audits = st.inner_audits()
    s = false_stop_rate(audits, level="inner")
    beat = sum(a.fitness > a.best_known for a in audits if a.best_known is not None)
    assert (s.n, s.false_stops) == (sum(a.best_known is not None for a in audits), beat)
    assert s.line().startswith(f"inner false-stop audit: {beat}/{s.n} audited stopped "
                               "evaluations beat the best inner fitness known at their stop")


def test_gesp_evo_run_prints_the_inner_false_stop_rate(tmp_path, capsys):
    from gesp_evo.cli import main

    sets = [f"{k}={v}" for k, v in TINY.items() if not isinstance(v, dict)]
    sets += ["nested.budget={evaluations: 6}", "nested.inner_audit={every: 2}"]
    assert main(["run", str(TWO_LEVEL), "--out", str(tmp_path / "r"), "--quiet",
                 *(x for s in sets for x in ("--set", s))]) == 0
    out = capsys.readouterr().out
    with Store.open(tmp_path / "r") as st:
        audits, meta = st.inner_audits(), st.meta()
    expected = false_stop_rate(audits, level="inner").line()
    assert audits and (f"{expected}; {meta['inner_audit_steps']} inner audit steps, not "
                       "counted in the budget") in out


def test_a_bad_inner_audit_is_one_line_exit_2(tmp_path):
    assert_run_refused(edited(TWO_LEVEL, {"nested.inner_audit": {"every": 0}}), tmp_path,
                       "nested.inner_audit.every: Input should be greater than 0")


def test_the_reports_nested_panel_shows_the_inner_false_stop_rate(tmp_path):
    from gesp_evo.analysis.nested import false_stop_cell
    from gesp_evo.analysis.report import write_report

    runs = tmp_path / "runs"
    audited, _ = run(runs, "audited", **ALONE, **{"nested.inner_audit": {"every": 1},
                                                  "reevaluate.final_episodes": 1})
    md = write_report([runs], tmp_path / "rep", gif_frames=20).read_text()
    with Store.open(audited) as st:
        audits, steps = st.inner_audits(), int(st.meta()["steps"])
    lines = md.splitlines()
    at = next(i for i, line in enumerate(lines) if line.startswith("| arm | runs | body"))
    header, row = lines[at], lines[at + 2]  # the panel's header, its rule, its one arm
    assert "| inner false-stop rate (95 % Wilson interval) |" in header
    cells = row.strip("|").split(" | ")
    names = header.strip("|").split(" | ")
    cell = dict(zip([n.strip() for n in names], [c.strip() for c in cells], strict=True))
    assert cell["inner false-stop rate (95 % Wilson interval)"] == false_stop_cell(
        false_stop_rate(audits, level="inner"))
    total = sum(a.steps for a in audits)
    assert cell["audit steps (outside the budget)"] == (
        f"{total:,} in {len(audits)} inner audits ({100 * total / steps:.1f} % on top of "
        f"{steps:,})")
