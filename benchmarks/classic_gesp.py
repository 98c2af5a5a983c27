"""GESP on classic control at equal compute (simulated steps), as in the paper's classic-control runs.

CartPole-v1: f[t] = t while the pole is up, so GESP can never fire; the ratio of evaluations to
Standard must be exactly 1.00. Pendulum-v1: Standard vs GESP with t_grace = 0.2 and 0.5 of
t_max, under both censoring policies. For each: evaluations per simulated step relative to
Standard, and the return of each run's final best policy re-evaluated on 10 fixed start states
(the best return *seen* with random starts flatters whoever runs more full episodes), with the
two-sided Mann-Whitney p-value against Standard.

    python benchmarks/classic_gesp.py [--seeds 30] [--steps 200000] [--jobs 2] [--out DIR]

Runs go through the ordinary platform (``gesp-evo compare`` machinery), so finished runs are
kept in ``--out`` and re-running the script only adds what is missing.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np
import yaml

from gesp_evo.analysis.runs import load_runs
from gesp_evo.analysis.stats import mann_whitney
from gesp_evo.analysis.summary import summarize_panel
from gesp_evo.experiment.suite import run_suite

ROOT = Path(__file__).resolve().parents[1]

PENDULUM_VARIANTS = {
    "standard": {"stopper": {"type": "never"}},
    "gesp0.2-value_at_stop": {"stopper": {"type": "gesp", "grace_fraction": 0.2, "rule": "paper"},
                              "learner.censoring": "value_at_stop"},
    "gesp0.2-rank_below": {"stopper": {"type": "gesp", "grace_fraction": 0.2, "rule": "paper"},
                           "learner.censoring": "rank_below_completed"},
    "gesp0.5-value_at_stop": {"stopper": {"type": "gesp", "grace_fraction": 0.5, "rule": "paper"},
                              "learner.censoring": "value_at_stop"},
    "gesp0.5-rank_below": {"stopper": {"type": "gesp", "grace_fraction": 0.5, "rule": "paper"},
                           "learner.censoring": "rank_below_completed"},
}
CARTPOLE_VARIANTS = {
    "standard": {"stopper": {"type": "never"}},
    "gesp0.2": {"stopper": {"type": "gesp", "grace_fraction": 0.2, "rule": "paper"}},
}


def write_suite(out: Path, name: str, base: str, variants: dict, seeds: int, steps: int) -> Path:
    suite = {
        "name": name, "base": str(ROOT / "configs" / "classic" / base),
        "seeds": list(range(seeds)), "axes": {"stopper": variants},
        "set": {"budget.steps": steps, "reevaluate.final_episodes": 10},
    }
    out.mkdir(parents=True, exist_ok=True)
    path = out / f"{name}.yaml"
    path.write_text(yaml.safe_dump(suite, sort_keys=False))
    return path


def table(runs_dir: Path, title: str) -> None:
    runs = load_runs([runs_dir])
    variants: dict[str, list] = {}
    for r in runs:
        variants.setdefault(r.labels["stopper"], []).append(r)
    variants = {"standard": variants.pop("standard"), **variants}
    budget, rows = summarize_panel(variants)
    std = rows[0]
    print(f"\n## {title}: {len(variants['standard'])} seeds, {budget:,.0f} simulated steps each\n")
    print("| variant | evaluations (median) | ratio vs Standard (total / per-seed median) "
          "| stopped | best seen f (median) | re-evaluated f, 10 fixed starts (median [IQR]) "
          "| p vs Standard |")
    print("|---|---|---|---|---|---|---|")
    for r in rows:
        q1, med, q3 = np.percentile(r.reeval, [25, 50, 75])
        p = mann_whitney(r.reeval, std.reeval) if r is not std else float("nan")
        print(f"| {r.variant} | {np.median(r.evaluations):.0f} | {r.ratio_total:.2f} / "
              f"{r.ratio_per_seed:.2f} | {100 * r.stopped_share:.0f} % | "
              f"{np.median(r.final_train):.1f} | {med:.1f} [{q1:.1f}, {q3:.1f}] | "
              f"{'-' if r is std else f'{p:.3g}'} |")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=30)
    ap.add_argument("--steps", type=int, default=200_000, help="Pendulum budget per run")
    ap.add_argument("--cartpole-steps", type=int, default=100_000)
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--out", default=str(ROOT / "runs" / "bench_classic"))
    args = ap.parse_args()
    out = Path(args.out)
    t0 = time.perf_counter()
    for name, base, variants, steps in [
        ("cartpole", "cartpole.yaml", CARTPOLE_VARIANTS, args.cartpole_steps),
        ("pendulum", "pendulum.yaml", PENDULUM_VARIANTS, args.steps),
    ]:
        suite = write_suite(out, name, base, variants, args.seeds, steps)
        run_suite(suite, out / name, jobs=args.jobs, progress=True)
        table(out / name, f"{name} (linear policy, CMA-ES)")
    print(f"\nwall time {time.perf_counter() - t0:.0f} s ({args.jobs} jobs)")


if __name__ == "__main__":
    main()
