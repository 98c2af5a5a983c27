"""Nested morphology evolution at equal compute: Standard vs GESP vs GESP + two-level stopping.

L-System bodies evolve under (mu + lambda); each body's oscillators are learned by a fresh
CMA-ES (40 inner evaluations). Arms differ only in stopping: none; GESP on every inner
evaluation (t_grace = 130 frames, a fresh reference per body); and GESP on inner evaluations plus
GESP on each body's learning curve (grace = a quarter of the inner budget). Every run gets the
same budget of simulated frames, counting every inner evaluation. Prints bodies and inner
evaluations per million frames, their ratios to Standard, the best body's training fitness and
its no-stopping re-evaluation (10000 frames, test mode), with two-sided Mann-Whitney p-values.

    python benchmarks/nested_gesp.py [--seeds 5] [--frames 3000000] [--jobs 2] [--out DIR]

Finished runs are kept in --out, so an interrupted benchmark continues where it stopped.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np
import yaml

from gesp_evo.analysis.runs import RunData, load_runs
from gesp_evo.analysis.stats import mann_whitney, median_iqr
from gesp_evo.experiment.store import Store
from gesp_evo.experiment.suite import run_suite

ROOT = Path(__file__).resolve().parents[1]
VARIANTS = {
    "standard": {"stopper": {"type": "never"}},
    "gesp": {"stopper": {"type": "gesp", "t_grace": 130, "rule": "paper"}},
    "gesp_two_level": {"stopper": {"type": "gesp", "t_grace": 130, "rule": "paper"},
                       "nested.body_stopper": {"type": "gesp", "grace_fraction": 0.25, "rule": "paper"}},
}


def inner_within(r: RunData, budget: float) -> int:
    """Inner evaluations of the bodies that finished within ``budget`` frames."""
    s = Store.open(r.path)
    try:
        return int(sum(b["inner_evaluations"] for b in s.bodies() if b["cum_steps"] <= budget))
    finally:
        s.close()


def final_reeval(r: RunData) -> float:
    s = Store.open(r.path)
    try:
        vals = [e["fitness"] for e in s.reevaluations("final")]
    finally:
        s.close()
    return float(vals[0]) if vals else float("nan")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=5)
    ap.add_argument("--frames", type=int, default=3_000_000)
    ap.add_argument("--inner", type=int, default=40, help="inner evaluations per body")
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--out", default=str(ROOT / "runs" / "bench_nested"))
    args = ap.parse_args()
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    suite = {
        "name": "bench_nested", "base": str(ROOT / "configs" / "nested" / "lsystem_standard.yaml"),
        "seeds": list(range(2, 2 + args.seeds)), "axes": {"stopper": VARIANTS},
        "set": {"budget.steps": args.frames, "nested.budget.evaluations": args.inner,
                "learner.mu": 4, "learner.lambda": 8, "reevaluate.final_episodes": 1},
    }
    path = out / "suite.yaml"
    path.write_text(yaml.safe_dump(suite, sort_keys=False))
    t0 = time.perf_counter()
    run_suite(path, out / "runs", jobs=args.jobs, progress=True)
    wall = time.perf_counter() - t0

    runs = load_runs([out / "runs"])
    by: dict[str, list[RunData]] = {k: [] for k in VARIANTS}
    for r in runs:
        by[r.labels["stopper"]].append(r)
    budget = min(float(min(r.cum_steps[-1] for r in runs)), float(args.frames))
    per_m = 1e6 / budget
    bodies = {k: [r.evaluations_within(budget) for r in rs] for k, rs in by.items()}
    inner = {k: [inner_within(r, budget) for r in rs] for k, rs in by.items()}
    train = {k: [r.final_best(budget) for r in rs] for k, rs in by.items()}
    test = {k: [final_reeval(r) for r in rs] for k, rs in by.items()}

    def ratio(values: dict[str, list[int]], k: str, base: str) -> str:
        total = sum(values[k]) / max(sum(values[base]), 1)
        return f"{total:.2f}x"

    keys = list(VARIANTS)
    print(f"\n## Nested L-System, {args.seeds} seeds, {budget:,.0f} simulated frames per run, "
          f"{args.inner} inner CMA-ES evaluations per body\n")
    print("| | " + " | ".join(keys) + " |")
    print("|---|" + "---|" * len(keys))
    rows = {
        "bodies per M frames": [median_iqr([b * per_m for b in bodies[k]], ".2f") for k in keys],
        "bodies vs standard": [ratio(bodies, k, "standard") for k in keys],
        "bodies vs gesp": [ratio(bodies, k, "gesp") for k in keys],
        "inner evaluations per M frames": [median_iqr([i * per_m for i in inner[k]], ".0f")
                                           for k in keys],
        "frames per inner evaluation": [f"{budget * len(by[k]) / max(sum(inner[k]), 1):.0f}"
                                        for k in keys],
        "best body, training f": [median_iqr(train[k], ".2f") for k in keys],
        "best body, re-evaluated f": [median_iqr(test[k], ".2f") for k in keys],
    }
    for name, vals in rows.items():
        print(f"| {name} | " + " | ".join(vals) + " |")
    print("\nTwo-sided Mann-Whitney on the best body's re-evaluated f (alpha 0.01):")
    for a, b in (("gesp", "standard"), ("gesp_two_level", "standard"), ("gesp_two_level", "gesp")):
        p = mann_whitney(test[a], test[b])
        verdict = "significantly different" if p < 0.01 else "not significantly different"
        print(f"  {a} vs {b}: p = {p:.3g} ({verdict}; medians {np.median(test[a]):.2f} vs "
              f"{np.median(test[b]):.2f})")
    print(f"\nsimulated frames: {sum(int(r.cum_steps[-1]) for r in runs):,}; wall time {wall:.0f} s "
          f"with {args.jobs} jobs")


if __name__ == "__main__":
    main()
