"""GESP on the six MuJoCo tasks at equal compute (simulated steps), the paper's mujoco section.

For each task: Standard vs GESP (t_grace = 0.2 t_max), CMA-ES on a linear policy
(``configs/mujoco/``). Ant, hopper and walker2d run twice: with the task's own stopper (the
episode ends when the agent is unhealthy) and without it (``terminate_when_unhealthy: false``,
the paper's second experiment). Per task: evaluations GESP / Standard at the same simulated
steps, and the return of each run's final best policy re-evaluated on 5 fixed start states
without stopping (the best return *seen* with random starts flatters whoever runs more
episodes), with the two-sided Mann-Whitney p-value, next to what the paper found.

    python benchmarks/mujoco_gesp.py [--seeds 5] [--steps 100000] [--jobs 1] [--out DIR]
                                     [--tasks hopper,walker2d_no_unhealthy_stop]

Runs go through the ordinary platform (``gesp-evo compare`` machinery), so finished runs are
kept in ``--out`` and re-running the script only adds what is missing. BLAS is pinned to one
thread: with ``--jobs 1`` on a small shared machine, pycma's eigendecompositions otherwise spend
more time fighting for cores (0.29 s instead of 0.005 s per 224 x 224 ``eigh``) than the
simulator spends on Ant.
"""

from __future__ import annotations

import os

for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")  # before numpy is imported (and in every --jobs worker)

import argparse  # noqa: E402
import math  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import yaml  # noqa: E402

from gesp_evo.analysis.runs import load_runs  # noqa: E402
from gesp_evo.analysis.stats import mann_whitney, median_iqr  # noqa: E402
from gesp_evo.analysis.summary import summarize_panel  # noqa: E402
from gesp_evo.experiment.suite import run_suite  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
CONFIGS = ROOT / "configs" / "mujoco"

#: benchmark label -> (Standard config in configs/mujoco, the task's own stopper, paper's finding)
TASKS: dict[str, tuple[str, str, str]] = {
    "half_cheetah": ("half_cheetah.yaml", "none",
                     "GESP better at equal time (significant); ratio > 1"),
    "inverted_double_pendulum": ("inverted_double_pendulum.yaml", "pole falls (always on)",
                                 "no difference in performance or time (ratio ~1)"),
    "swimmer": ("swimmer.yaml", "none", "GESP better, not significant; ratio > 1"),
    "ant": ("ant.yaml", "unhealthy: on",
            "GESP better (significant until 1600 s); saves time alongside the stopper, less"),
    "hopper": ("hopper.yaml", "unhealthy: on", "no difference; ratio ~1"),
    "walker2d": ("walker2d.yaml", "unhealthy: on", "no difference; ratio ~1"),
    "ant_no_unhealthy_stop": ("ant_no_unhealthy_stop.yaml", "unhealthy: off",
                              "GESP saves a lot of time; ratio well above 1"),
    "hopper_no_unhealthy_stop": ("hopper_no_unhealthy_stop.yaml", "unhealthy: off",
                                 "ratio a lot higher than with the stop on"),
    "walker2d_no_unhealthy_stop": ("walker2d_no_unhealthy_stop.yaml", "unhealthy: off",
                                   "ratio a lot higher than with the stop on"),
}
VARIANTS = {
    "standard": {"stopper": {"type": "never"}},
    "gesp": {"stopper": {"type": "gesp", "grace_fraction": 0.2, "rule": "paper"}},
}
REEVAL_EPISODES = 5


def write_suite(out: Path, name: str, base: str, seeds: int, steps: int) -> Path:
    suite = {
        "name": name, "base": str(CONFIGS / base), "seeds": list(range(seeds)),
        "axes": {"stopper": VARIANTS},
        "set": {"budget.steps": steps, "reevaluate.final_episodes": REEVAL_EPISODES},
    }
    out.mkdir(parents=True, exist_ok=True)
    path = out / f"{name}.yaml"
    path.write_text(yaml.safe_dump(suite, sort_keys=False))
    return path


def row(runs_dir: Path, name: str, own: str, paper: str) -> str:
    runs = load_runs([runs_dir])
    variants: dict[str, list] = {}
    for r in runs:
        variants.setdefault(r.labels["stopper"], []).append(r)
    variants = {"standard": variants.pop("standard"), **variants}
    budget, (std, gesp) = summarize_panel(variants)
    p = mann_whitney(gesp.reeval, std.reeval)
    med = sorted(std.evaluations)[len(std.evaluations) // 2], sorted(gesp.evaluations)[
        len(gesp.evaluations) // 2]
    return (f"| {name} | {own} | {std.runs} | {budget:,.0f} | {med[0]} / {med[1]} | "
            f"**{gesp.ratio_total:.2f}** / {gesp.ratio_per_seed:.2f} | "
            f"{100 * gesp.stopped_share:.0f} % | {median_iqr(std.reeval, '.0f')} | "
            f"{median_iqr(gesp.reeval, '.0f')} | {'n/a' if math.isnan(p) else f'{p:.2g}'} | "
            f"{paper} |")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=5)
    ap.add_argument("--steps", type=int, default=100_000, help="simulated steps per run")
    ap.add_argument("--jobs", type=int, default=1)
    ap.add_argument("--tasks", default=",".join(TASKS), help="comma-separated subset of: "
                    + ", ".join(TASKS))
    ap.add_argument("--out", default=str(ROOT / "runs" / "bench_mujoco"))
    args = ap.parse_args()
    out = Path(args.out)
    names = [t.strip() for t in args.tasks.split(",") if t.strip()]
    unknown = sorted(set(names) - set(TASKS))
    if unknown:
        ap.error(f"unknown task(s): {', '.join(unknown)}")
    t0 = time.perf_counter()
    lines = []
    for name in names:
        base, own, paper = TASKS[name]
        t1 = time.perf_counter()
        suite = write_suite(out, name, base, args.seeds, args.steps)
        run_suite(suite, out / name, jobs=args.jobs, progress=False)
        lines.append(row(out / name, name, own, paper))
        print(lines[-1], f"({time.perf_counter() - t1:.0f} s)", flush=True)
    print(f"\n## MuJoCo v5, linear policy, CMA-ES: Standard vs GESP (t_grace = 0.2 t_max), "
          f"{args.seeds} seeds per arm, {args.steps:,} simulated steps per run\n")
    print("| task | task's own stopper | seeds | steps | evaluations Std / GESP (median) "
          "| ratio GESP/Std (total / per-seed median) | GESP stopped | re-evaluated return, "
          f"Standard (median [IQR], {REEVAL_EPISODES} fixed starts) | GESP | p (Mann-Whitney) "
          "| paper |")
    print("|---|---|---|---|---|---|---|---|---|---|---|")
    print("\n".join(lines))
    print(f"\nwall time {time.perf_counter() - t0:.0f} s ({args.jobs} jobs)")


if __name__ == "__main__":
    main()
