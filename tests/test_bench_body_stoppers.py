"""The body-stopper benchmark's table code, on hand-made runs and on a tiny real grid."""

from __future__ import annotations

import dataclasses
import importlib.util
import math
import sys
from pathlib import Path
from typing import Any

import numpy as np
import pytest

from gesp_evo.analysis.audit import false_stop_rate
from gesp_evo.analysis.runs import load_runs
from gesp_evo.experiment.store import Store
from gesp_evo.experiment.suite import run_suite

ROOT = Path(__file__).resolve().parents[1]


def _bench() -> Any:
    spec = importlib.util.spec_from_file_location("body_stoppers", ROOT / "benchmarks" / "body_stoppers.py")
    assert spec is not None and spec.loader is not None
    mod = importlib.util.module_from_spec(spec)
    sys.modules["body_stoppers"] = mod
    spec.loader.exec_module(mod)
    return mod


bench = _bench()


def _facts(rows: list[tuple[int, float]], direction: str = "maximize") -> Any:
    return bench.RunFacts(seed=0, bodies=0, reeval=math.nan, best_rows=rows, audits=[],
                          audit_steps=0, wall=1.0, direction=direction, halted=0)


def test_steps_to_target_is_the_first_best_row_at_or_above_it_within_the_budget() -> None:
    f = _facts([(100, 1.0), (250, 2.0), (400, 3.5), (900, 5.0)])
    assert bench.steps_to(f, 2.0, 1000) == 250.0
    assert bench.steps_to(f, 3.0, 1000) == 400.0
    assert bench.steps_to(f, 5.0, 800) == math.inf  # reached only after the budget
    assert bench.steps_to(f, 6.0, 1000) == math.inf
    assert bench.best_at(f, 399) == 2.0
    assert math.isnan(bench.best_at(f, 99))
    low = _facts([(100, 5.0), (300, 2.0)], direction="minimize")
    assert bench.steps_to(low, 3.0, 1000) == 300.0


def test_median_counts_never_as_infinite() -> None:
    assert bench.median_with_inf([300.0, 100.0, math.inf]) == 300.0
    assert bench.median_with_inf([100.0, 300.0, math.inf, math.inf]) == math.inf
    assert bench.median_with_inf([100.0, 300.0, 500.0, math.inf]) == 400.0


def test_follow_up_grace_is_one_percent_of_the_cap_in_inner_evaluations() -> None:
    w = bench.WORLDS["2d"]
    assert bench.share_grace(w) == 1  # 1 % of 12 500 frames is 0.1 episodes: at least 1
    big = dataclasses.replace(w, steps=10_000_000)
    assert bench.share_grace(big) == round(0.01 * 0.05 * 10_000_000 / w.t_max) == 4


@pytest.fixture(scope="module")
def grid(tmp_path_factory: pytest.TempPathFactory) -> tuple[Any, Path]:
    w = dataclasses.replace(bench.WORLDS["2d"], t_max=200, inner=8, popsize=4, steps=6000,
                            mu=1, lam=2, task={"task.t_max": 200, "task.reeval_t_max": 200})
    out = tmp_path_factory.mktemp("bench")
    path = bench.suite_file("2d", w, range(2), ["standard", "inner+no_gain", "share+no_gain"],
                            out, audit_every=1)
    run_suite(path, out / "2d", jobs=1, progress=False)
    return w, out / "2d"


def test_table_on_a_tiny_grid_matches_an_independent_reading_of_the_stores(
        grid: tuple[Any, Path]) -> None:
    w, runs_dir = grid
    runs = load_runs([runs_dir])
    text = bench.table("2d", w, runs)
    main, audit_part = text.split("\n\nAudits")
    rows = {line.split(" | ")[0].lstrip("| "): line.split(" | ") for line in main.splitlines()
            if line.startswith("| ") and not line.startswith("| arm")}
    assert list(rows) == ["standard", "inner+no_gain", "share+no_gain"]
    assert rows["standard"][-1].strip(" |") == "1x (by definition)"
    by: dict[str, list[Any]] = {}
    for r in runs:
        by.setdefault(r.labels["arm"], []).append(r)
    # the target and the steps to it, from the evaluations table instead of the best table
    target = float(np.median([r.best_at(np.array([w.steps]))[0] for r in by["standard"]]))
    assert f"f = {target:.4g}" in text
    std_ts: list[float] = []
    for arm in ("standard", "inner+no_gain", "share+no_gain"):  # standard first
        rs = by[arm]
        ts = []
        for r in rs:
            best = r.best_so_far()
            hit = np.flatnonzero((best >= target) & (r.cum_steps <= w.steps))
            ts.append(float(r.cum_steps[hit[0]]) if len(hit) else math.inf)
        assert rows[arm][9] == f"{sum(map(math.isfinite, ts))}/{len(rs)}"
        t = bench.median_with_inf(ts)
        if arm == "standard":
            std_ts = [min(x, w.steps) for x in ts]
        else:
            t_std = float(np.median(std_ts))
            assert rows[arm][-1].strip(" |") == (f"{t_std / t:.2f}x" if math.isfinite(t)
                                                 else "never (median seed)")
        # the false-stop rate: the audits of every seed pooled
        audits = []
        for r in rs:
            s = Store.open(r.path)
            try:
                audits += s.audits()
            finally:
                s.close()
        if arm == "standard":
            assert rows[arm][6] == "-"
        else:
            a = false_stop_rate(audits)
            assert a.n > 0, "the tiny grid must audit at least one halted body with a best known"
            assert rows[arm][6] == (f"{a.rate:.1%} [{a.low:.1%}, {a.high:.1%}] "
                                    f"({a.false_stops}/{a.n})")
            assert f"| {arm} | {len(audits)} | " in audit_part
