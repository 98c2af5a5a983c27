"""Nested morphology evolution in the arenas at equal simulated steps: Standard vs GESP vs
GESP + two-level stopping.

Wheeled bodies (``gesp_evo.encodings.wheeled``) evolve under (mu + lambda); each body's Elman
controller (sized by its sensors and wheels) is learned by a fresh NIPES with the arena
experiment's parameters. Arms differ only in stopping: none; GESP on every inner evaluation
(t_grace = 0.2 t_max, the simple rule, reference updated after every evaluation); and GESP on
inner evaluations plus GESP on each body's learning curve (grace = a quarter of the inner
budget). Every run gets the same budget of simulated steps over all its inner evaluations; the
outer loop checks it between generations, so runs overshoot it by up to a generation and every
figure below counts only the bodies that finished within it.

Prints, per arena and arm: inner evaluations per 1,000 simulated seconds and the ratio to
Standard, bodies per 100,000 steps and the ratios to Standard and to GESP, the best eligible
body's coverage (cells of 64) within the budget with a two-sided Mann-Whitney p against
Standard (alpha 0.01), and the wall seconds. The full-size default (5 seeds per arm, both
arenas) needs hours; ``--seeds 2 --steps 50000 --inner 30`` is a ~20-minute single-core run,
too few seeds for any test to reach significance (say so when quoting it).

    python benchmarks/nested_arena.py [--seeds 5] [--steps 150000] [--inner 40] [--jobs 1]
                                      [--arenas obstacles hard_race] [--out DIR]

Finished runs are kept in --out, so an interrupted benchmark continues where it stopped.
"""

from __future__ import annotations

import argparse
import math
import time
from pathlib import Path

import numpy as np
import yaml

from gesp_evo.analysis.runs import RunData, load_runs
from gesp_evo.analysis.stats import mann_whitney, median_iqr
from gesp_evo.experiment.store import Store
from gesp_evo.experiment.suite import run_suite

ROOT = Path(__file__).resolve().parents[1]
GESP = {"type": "gesp", "grace_fraction": 0.2, "rule": "simple"}
VARIANTS = {
    "standard": {"stopper": {"type": "never"}},
    "gesp": {"stopper": GESP},
    "gesp_two_level": {"stopper": GESP,
                       "nested.body_stopper": {"type": "gesp", "grace_fraction": 0.25, "rule": "paper"}},
}


def within(r: RunData, budget: float) -> tuple[int, int, float]:
    """(bodies, inner evaluations, best eligible body fitness) of the bodies that finished
    within ``budget`` simulated steps."""
    s = Store.open(r.path)
    try:
        done = [b for b in s.bodies() if b["cum_steps"] <= budget]
    finally:
        s.close()
    ok = [b["fitness"] for b in done if b["eligible"] and b["outcome"] != "failed"
          and math.isfinite(b["fitness"])]
    return len(done), int(sum(b["inner_evaluations"] for b in done)), max(ok, default=math.nan)


def wall_of(r: RunData) -> float:
    s = Store.open(r.path)
    try:
        return float(s.meta().get("wall_seconds") or math.nan)
    finally:
        s.close()


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=5)
    ap.add_argument("--steps", type=int, default=150_000, help="simulated steps per run")
    ap.add_argument("--inner", type=int, default=40, help="inner NIPES evaluations per body")
    ap.add_argument("--mu", type=int, default=3)
    ap.add_argument("--lam", type=int, default=3, help="outer lambda")
    ap.add_argument("--jobs", type=int, default=1)
    ap.add_argument("--arenas", nargs="+", default=["obstacles", "hard_race"])
    ap.add_argument("--out", default=str(ROOT / "runs" / "bench_arena_nested"))
    args = ap.parse_args()
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    suite = {
        "name": "bench_arena_nested",
        "base": str(ROOT / "configs" / "nested" / "arena_obstacles_standard.yaml"),
        "seeds": list(range(args.seeds)),
        "axes": {"arena": {a: {"task.arena": a} for a in args.arenas}, "stopper": VARIANTS},
        "set": {"budget.steps": args.steps, "nested.budget.evaluations": args.inner,
                "learner.mu": args.mu, "learner.lambda": args.lam,
                "reevaluate.final_episodes": 0},
    }
    path = out / "suite.yaml"
    path.write_text(yaml.safe_dump(suite, sort_keys=False))
    t0 = time.perf_counter()
    run_suite(path, out / "runs", jobs=args.jobs, progress=True)
    wall = time.perf_counter() - t0

    runs = load_runs([out / "runs"])
    budget = float(args.steps)
    keys = list(VARIANTS)
    for arena in args.arenas:
        by: dict[str, list[RunData]] = {k: [] for k in keys}
        for r in runs:
            if r.labels["arena"] == arena:
                by[r.labels["stopper"]].append(r)
        stats = {k: [within(r, budget) for r in rs] for k, rs in by.items()}
        bodies = {k: [s[0] for s in v] for k, v in stats.items()}
        inner = {k: [s[1] for s in v] for k, v in stats.items()}
        cells = {k: [64 * s[2] for s in v] for k, v in stats.items()}
        walls = {k: [wall_of(r) for r in rs] for k, rs in by.items()}
        sim_s = budget * 0.1

        def ratio(values: dict[str, list[int]], k: str, base: str) -> str:
            return f"{sum(values[k]) / max(sum(values[base]), 1):.2f}x"

        print(f"\n## Nested {arena}: {len(by['standard'])} seeds per arm, {budget:,.0f} simulated "
              f"steps ({sim_s:,.0f} s) per run, {args.inner} inner NIPES evaluations per body, "
              f"(mu + lambda) = ({args.mu} + {args.lam})\n")
        print("| | " + " | ".join(keys) + " |")
        print("|---|" + "---|" * len(keys))
        rows = {
            "inner evaluations per 1000 sim-s": [
                median_iqr([i * 1000 / sim_s for i in inner[k]], ".1f") for k in keys],
            "inner evaluations vs standard": [ratio(inner, k, "standard") for k in keys],
            "bodies per 100k steps": [median_iqr([b * 1e5 / budget for b in bodies[k]], ".1f")
                                      for k in keys],
            "bodies vs standard": [ratio(bodies, k, "standard") for k in keys],
            "bodies vs gesp": [ratio(bodies, k, "gesp") for k in keys],
            "best body coverage (cells of 64)": [median_iqr(cells[k], ".1f") for k in keys],
            "p vs standard (Mann-Whitney)": ["-"] + [
                f"{mann_whitney(cells[k], cells['standard']):.2g}" for k in keys[1:]],
            "wall s per run": [median_iqr(walls[k], ".0f") for k in keys],
        }
        for name, vals in rows.items():
            print(f"| {name} | " + " | ".join(vals) + " |")
        for k in keys[1:]:
            p = mann_whitney(cells[k], cells["standard"])
            verdict = ("n/a (too few seeds)" if not np.isfinite(p) else
                       "significantly different" if p < 0.01 else "not significantly different")
            print(f"  {k} vs standard, best coverage: p = {p:.3g} ({verdict})")
    total = sum(int(r.cum_steps[-1]) for r in runs)
    print(f"\nsimulated steps (all runs, overshoot included): {total:,}; wall time {wall:.0f} s "
          f"with --jobs {args.jobs}")


if __name__ == "__main__":
    main()
