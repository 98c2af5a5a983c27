"""The paper's L-System experiment at equal compute: Standard vs problem-specific vs GESP.

Each run evolves L-System creatures (population 100, tournament 4, no elitism) on the rough
terrain for the same budget of simulated frames; each generation's best is re-evaluated for
10000 frames without any stopper (the "test f" of the paper). Prints the original experiment's
results table (docs/modular2d.md) for these runs next to the original's values, and two-sided
Mann-Whitney p-values.

    python benchmarks/lsystem_gesp.py [--seeds 10] [--frames 2000000] [--jobs 2] [--out DIR]

Finished runs are kept in --out, so an interrupted benchmark continues where it stopped.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np
import yaml

from gesp_evo.analysis.report import mann_whitney, median_iqr
from gesp_evo.analysis.runs import RunData, load_runs
from gesp_evo.experiment.suite import run_suite

ROOT = Path(__file__).resolve().parents[1]
VARIANTS = {
    "standard": {"stopper": {"type": "never"}},
    "problem_specific": {"stopper": {"type": "progress_rate", "rate": 0.04}},
    "gesp": {"stopper": {"type": "gesp", "t_grace": 130}},
}
PAPER = {  # docs/modular2d.md, "Results" (30 seeds, 15000 s wall-clock budget): median [Q1, Q3]
    "evaluations": ("850 [700, 975]", "8 200 [6 500, 10 200]", "3 750 [2 300, 4 575]"),
    "ratio": ("1", "8.7x / 10.1x", "4.1x / 4.2x"),
    "frames per evaluation": ("4 686", "304", "830"),
    "best training f": ("25.08 [24.29, 26.33]", "14.02 [11.82, 24.74]", "24.50 [24.08, 26.05]"),
    "best test f": ("24.72 [23.99, 26.87]", "24.12 [22.94, 24.89]", "24.61 [23.87, 26.63]"),
}


def med_iqr(values: list[float]) -> str:
    return median_iqr(values, ".2f")


def best_test(r: RunData, budget: float) -> float:
    """Running maximum of the per-generation re-evaluations whose generation ended in budget."""
    last = {}
    for g, c in zip(r.generation, r.cum_steps, strict=True):
        last[int(g)] = int(c)
    vals = [f for g, f in r.reeval_generation if last.get(g, np.inf) <= budget and np.isfinite(f)]
    return max(vals) if vals else float("nan")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=10)
    ap.add_argument("--frames", type=int, default=2_000_000)
    ap.add_argument("--population", type=int, default=100)
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--out", default=str(ROOT / "runs" / "bench_lsystem"))
    args = ap.parse_args()
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    suite = {
        "name": "bench_lsystem", "base": str(ROOT / "configs" / "modular2d" /
                                             "lsystem_standard.yaml"),
        "seeds": list(range(2, 2 + args.seeds)), "axes": {"stopper": VARIANTS},
        "set": {"budget.steps": args.frames, "learner.population": args.population,
                "stopper_sync": 1},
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
    budget = float(min(r.cum_steps[-1] for r in runs))
    budget = min(budget, float(args.frames))
    evals = {k: [r.evaluations_within(budget) for r in rs] for k, rs in by.items()}
    std_by_seed = {r.seed: r.evaluations_within(budget) for r in by["standard"]}
    train = {k: [r.final_best(budget) for r in rs] for k, rs in by.items()}
    test = {k: [best_test(r, budget) for r in rs] for k, rs in by.items()}
    frames_per = {k: budget * len(rs) / max(sum(evals[k]), 1) for k, rs in by.items()}

    def ratio(k: str) -> str:
        total = sum(evals[k]) / max(sum(evals["standard"]), 1)
        per = [r.evaluations_within(budget) / std_by_seed[r.seed] for r in by[k]
               if std_by_seed.get(r.seed)]
        return f"{total:.1f}x / {np.median(per):.1f}x"

    print(f"\n## L-System, {args.seeds} seeds, {budget:,.0f} simulated frames per run "
          f"(population {args.population}); this run next to the paper's (30 seeds, 15000 s)\n")
    print("| | Standard | Problem-specific | GESP | paper: Standard | PS | GESP |")
    print("|---|---|---|---|---|---|---|")
    keys = list(VARIANTS)
    rows = {
        "evaluations": [med_iqr([float(e) for e in evals[k]]) for k in keys],
        "ratio": ["1"] + [ratio(k) for k in keys[1:]],
        "frames per evaluation": [f"{frames_per[k]:.0f}" for k in keys],
        "best training f": [med_iqr(train[k]) for k in keys],
        "best test f": [med_iqr(test[k]) for k in keys],
    }
    for name, vals in rows.items():
        print(f"| {name} | " + " | ".join(vals) + " | " + " | ".join(PAPER[name]) + " |")
    print("\nTwo-sided Mann-Whitney on best test f (paper: GESP vs Standard p = 0.001 on the "
          "final test f):")
    for a, b in (("gesp", "standard"), ("problem_specific", "standard"),
                 ("gesp", "problem_specific")):
        print(f"  {a} vs {b}: p = {mann_whitney(test[a], test[b]):.3g}")
    print(f"  on best training f, gesp vs standard: p = "
          f"{mann_whitney(train['gesp'], train['standard']):.3g}")
    print(f"\nsimulated frames (training): {sum(int(r.cum_steps[-1]) for r in runs):,}; "
          f"wall time {wall:.0f} s with {args.jobs} jobs")


if __name__ == "__main__":
    main()
