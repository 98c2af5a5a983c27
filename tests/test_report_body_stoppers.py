"""The report's body-stopper panel: its numbers are the stores' (recomputed here with plain
SQL), arms without a body stopper show the per-M-steps numbers too, the fan figure is written
and on the page, and a flat run's report has no such panel. Tiny 2D nested runs (about a
second each)."""

from __future__ import annotations

import math
import sqlite3
from pathlib import Path
from statistics import median

import numpy as np

from gesp_evo.analysis.report import write_report
from gesp_evo.experiment.config import load_experiment
from gesp_evo.experiment.runner import run_experiment
from tests.body_stopper_runs import run

ROOT = Path(__file__).resolve().parents[1]
MEDIAN = {"nested.body_stopper": {"type": "median", "startup": 1}, "nested.audit": {"every": 1},
          "reevaluate.final_episodes": 1}
STANDARD = {"nested.body_stopper": None, "reevaluate.final_episodes": 1}


def wilson95(k: int, n: int) -> tuple[float, float]:
    """Wilson's score interval, written out again (z of a two-sided 95 % interval)."""
    z = 1.959963984540054
    p = k / n
    centre = (p + z * z / (2 * n)) / (1 + z * z / n)
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / (1 + z * z / n)
    return (0.0 if k == 0 else centre - half), (1.0 if k == n else centre + half)


def facts(db: Path, budget: float) -> dict:
    """What the panel should say of one run at ``budget`` steps, from the store's tables."""
    conn = sqlite3.connect(db)
    try:
        ev = conn.execute("SELECT id, generation, idx, cum_steps, outcome FROM evaluations "
                          "ORDER BY id").fetchall()
        first_gen = sum(1 for e in ev if e[1] == ev[0][1])
        n = max(sum(1 for e in ev if e[3] <= budget), first_gen)
        counted = ev[:n]
        keys = {(e[1], e[2]) for e in counted}
        inner = sum(conn.execute("SELECT inner_evaluations FROM bodies WHERE evaluation_id = ?",
                                 (e[0],)).fetchone()[0] for e in counted)
        inner_stopped = sum(conn.execute(
            "SELECT COUNT(*) FROM inner_evaluations WHERE body_id = ? AND outcome = 'stopped'",
            (e[0],)).fetchone()[0] for e in counted)
        has_audits = conn.execute("SELECT COUNT(*) FROM sqlite_master WHERE name = 'audits'"
                                  ).fetchone()[0]
        audits = [a for a in (conn.execute("SELECT generation, idx, best_known, fitness, steps "
                                           "FROM audits").fetchall() if has_audits else [])
                  if (a[0], a[1]) in keys]
        reeval = [r[0] for r in conn.execute(
            "SELECT fitness FROM reevaluations WHERE kind = 'final'")]
    finally:
        conn.close()
    frames = max(budget, float(counted[-1][3]))
    return {"bodies": n, "inner": inner, "inner_stopped": inner_stopped, "frames": frames,
            "steps": counted[-1][3],
            "halted": sum(e[4] == "stopped" for e in counted), "audits": audits,
            "reeval": float(np.mean(reeval))}


def expected_row(label: str, stopper: str, runs: list[dict]) -> str:
    bodies = sum(f["bodies"] for f in runs)
    halted = sum(f["halted"] for f in runs)
    audits = [a for f in runs for a in f["audits"]]
    cells = [label, str(len(runs)), stopper,
             f"{median(f['bodies'] * 1e6 / f['frames'] for f in runs):.2f}",
             f"{median(f['inner'] * 1e6 / f['frames'] for f in runs):.0f}",
             f"{halted}/{bodies} ({100 * halted / bodies:.0f} %)",
             f"{100 * sum(f['inner_stopped'] for f in runs) / sum(f['inner'] for f in runs):.0f} %"]
    if not audits:
        false, steps = "no audits", "-"
    else:
        known = [a for a in audits if a[2] is not None]
        k = sum(a[3] > a[2] for a in known)
        lo, hi = wilson95(k, len(known))
        regret = sum(max(0.0, a[3] - a[2]) for a in known) / len(known)
        false = f"{k}/{len(known)} = {k / len(known):.3g} [{lo:.3g}, {hi:.3g}], regret mean {regret:.3g}"
        total = sum(f["steps"] for f in runs)
        audit_steps = sum(a[4] for a in audits)
        steps = (f"{audit_steps:,} in {len(audits)} audits "
                 f"({100 * audit_steps / total:.1f} % on top of {total:,})")
    best = sorted(f["reeval"] for f in runs)
    q1, med, q3 = np.percentile(best, [25, 50, 75])
    return "| " + " | ".join([*cells, false, steps, f"{med:.4g} [{q1:.4g}, {q3:.4g}]", "-"]) + " |"


def test_the_body_stopper_panel_holds_the_stores_numbers(tmp_path):
    runs = tmp_path / "runs"
    std, _ = run(runs, "standard", **STANDARD)
    med2, _ = run(runs, "median_s2", **MEDIAN)
    med3, _ = run(runs, "median_s3", **MEDIAN, seed=3)
    md_path = write_report([runs], tmp_path / "rep", gif_frames=20)
    md = md_path.read_text()
    conn = [sqlite3.connect(db) for db in (std, med2, med3)]
    budget = min(c.execute("SELECT MAX(cum_steps) FROM evaluations").fetchone()[0] for c in conn)
    for c in conn:
        c.close()
    f_std, f2, f3 = (facts(db, budget) for db in (std, med2, med3))
    assert f2["audits"] and f2["halted"] and not f_std["halted"]  # the panel has things to show
    assert f"nested runs at {budget:,.0f} simulated steps" in md
    rows = {line.split(" | ")[0].lstrip("| "): line for line in md.splitlines()
            if line.startswith("| gesp")}
    want_med = expected_row("gesp+body_median", "`{type: median, startup: 1}`", [f2, f3])
    want_std = expected_row("gesp", "none", [f_std])
    assert rows == {"gesp+body_median": want_med, "gesp": want_std}
    fan = tmp_path / "rep" / "learning_curves_all_runs.png"
    assert fan.stat().st_size > 10_000
    page = (tmp_path / "rep" / "report.html").read_text()
    assert '<img alt="learning curves" src="data:image/png;base64,' in page
    assert "false-stop rate (95 % Wilson interval)" in page and "no audits" in page


def test_a_flat_run_has_no_body_stopper_panel(tmp_path):
    cfg, raw = load_experiment(ROOT / "configs/classic/pendulum_gesp.yaml",
                               {"budget.steps": 1000, "reevaluate.final_episodes": 0})
    run_experiment(cfg, raw, tmp_path / "flat", progress=False)
    md = write_report([tmp_path / "flat"], tmp_path / "rep").read_text()
    assert "## Results at equal compute" in md  # the report is there ...
    assert "## Nested runs" not in md and "bodies / M steps" not in md  # ... the panel is not
    assert not list((tmp_path / "rep").glob("learning_curves_*.png"))
