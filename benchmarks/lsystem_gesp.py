"""The paper's L-System experiment at equal compute: Standard vs problem-specific vs GESP.

Each run evolves L-System creatures (population 100, tournament 4, no elitism) on the rough
terrain for the same budget of simulated frames; each generation's best is re-evaluated for
10000 frames without any stopper (the "test f" of the paper). Prints the original experiment's
results table (docs/modular2d.md) for these runs next to the original's values, and two-sided
Mann-Whitney p-values.

    python benchmarks/lsystem_gesp.py [--seeds 10] [--frames 2000000] [--jobs 2] [--out DIR]

``--paper`` runs the comparison at the budget of the paper's Standard runs (4 M frames each:
850 evaluations of 4 686 frames, the paper's Table 1) for Standard, GESP as the paper states it
(``configs/modular2d/lsystem_gesp_paper.yaml``) and GESP as the original code ran it
(``lsystem_gesp_as_run.yaml``; ``--with-ps`` adds the wall-of-death stopper and then also prints
the default table for the first 2 M frames of the same runs), seed after seed,
and prints Table 1 and the frame-budget table (best-so-far at 0.5 / 1 / 2 / 4 M frames) beside
the paper's values:

    python benchmarks/lsystem_gesp.py --paper --seeds-from 2 --seeds 10 --jobs 1

Finished runs are kept in --out and a killed run resumes from its last generation, so the
paper's 30 seeds (2-31) can be collected over several sittings (``--seeds-from 12 --seeds 10``
next time); ``--table-only`` prints the tables of the seeds finished so far without running.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from gesp_evo.analysis.runs import RunData, load_runs
from gesp_evo.analysis.stats import mann_whitney, median_iqr
from gesp_evo.experiment.store import Store
from gesp_evo.experiment.suite import run_suite

ROOT = Path(__file__).resolve().parents[1]
CONFIGS = ROOT / "configs" / "modular2d"
VARIANTS = {
    "standard": {"stopper": {"type": "never"}},
    "problem_specific": {"stopper": {"type": "progress_rate", "rate": 0.04}},
    "gesp": {"stopper": {"type": "gesp", "t_grace": 130, "rule": "paper"}},
}
PAPER = {  # the paper's Table 1 (30 seeds, 15000 s wall-clock budget): median [Q1, Q3]
    "evaluations": ("850 [700, 975]", "8 200 [6 500, 10 200]", "3 750 [2 300, 4 575]"),
    "ratio": ("1", "8.7x / 10.1x", "4.1x / 4.2x"),
    "frames per evaluation": ("4 686", "304", "830"),
    "best training f": ("25.08 [24.29, 26.33]", "14.02 [11.82, 24.74]", "24.50 [24.08, 26.05]"),
    "best test f": ("24.72 [23.99, 26.87]", "24.12 [22.94, 24.89]", "24.61 [23.87, 26.63]"),
}

#: the default budget per run in simulated frames
DEFAULT_FRAMES = 2_000_000
#: --paper: the budget of the paper's Standard runs in simulated frames (Table 1: 850
#: evaluations of 4 686 frames each, about 4 M)
PAPER_FRAMES = 4_000_000
#: --paper arms: name -> the config file it runs (its whole content, at --paper's budget)
PAPER_ARMS = {
    "standard": "lsystem_standard.yaml",
    "gesp": "lsystem_gesp_paper.yaml",
    "gesp_as_run": "lsystem_gesp_as_run.yaml",
}
PS_ARM = "lsystem_problem_specific.yaml"
#: the paper's column each arm is read against
PAPER_COLUMN = {"standard": 0, "problem_specific": 1, "gesp": 2, "gesp_as_run": 2}

#: The paper's Table 1 rows (median [Q1, Q3] over 30 seeds; columns Standard, PS, GESP). The
#: paper's runs had a wall-clock budget of 15 000 s; GESP's column is the rule as its code ran.
PAPER_TABLE1 = {
    "generations completed": ("7.5 [6, 8.75]", "81 [64, 101]", "36.5 [22, 44.75]"),
    "evaluations incl. initial population": ("850 [700, 975]", "8 200 [6 500, 10 200]",
                                             "3 750 [2 300, 4 575]"),
    "evaluations vs Standard (totals / per-seed median)": ("1", "8.7x / 10.1x", "4.1x / 4.2x"),
    "frames per evaluation": ("4 686", "304", "830"),
    "final best training f": ("25.08 [24.29, 26.33]", "14.02 [11.82, 24.74]",
                              "24.50 [24.08, 26.05]"),
    "final test f (last generation's best)": ("24.23 [23.83, 26.87]", "22.67 [12.80, 23.74]",
                                              "23.56 [22.91, 24.04]"),
    "best test f over all generations": ("24.72 [23.99, 26.87]", "24.12 [22.94, 24.89]",
                                         "24.61 [23.87, 26.63]"),
}
#: The paper's frame-budget table: best-so-far training f at 0.5 / 1 / 2 / 4 M simulated frames
#: (frames of the main process; the paper's initial population is not counted, ours is).
PAPER_FRAME_BUDGET = {
    0.5e6: ("22.84 [14.64, 24.07]", "12.97 [11.18, 17.05]", "24.33 [23.19, 25.08]"),
    1e6: ("23.80 [20.36, 24.45]", "13.39 [11.54, 22.79]", "24.45 [23.79, 25.08]"),
    2e6: ("24.39 [23.38, 25.16]", "14.02 [11.82, 24.25]", "24.50 [23.93, 25.48]"),
    4e6: ("25.02 [24.15, 26.30]", "14.02 [11.82, 24.74]", "24.50 [24.08, 26.05]"),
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


def last_test(r: RunData, budget: float) -> float:
    """The re-evaluation of the last generation finished within budget (the paper's last
    line: the final generation's best, not the best of all time)."""
    last = {}
    for g, c in zip(r.generation, r.cum_steps, strict=True):
        last[int(g)] = int(c)
    vals = [(g, f) for g, f in r.reeval_generation if last.get(g, np.inf) <= budget]
    return float(max(vals)[1]) if vals else float("nan")


def generations_within(r: RunData, budget: float) -> int:
    """Generations whose last evaluation finished within ``budget`` frames."""
    ends: dict[int, int] = {}
    for g, c in zip(r.generation, r.cum_steps, strict=True):
        ends[int(g)] = int(c)
    return sum(1 for c in ends.values() if c <= budget)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=10, help="how many seeds")
    ap.add_argument("--seeds-from", type=int, default=2, help="the first seed (paper: 2-31)")
    ap.add_argument("--frames", type=int, default=None,
                    help="simulated frames per run (default 2 M; --paper: 4 M)")
    ap.add_argument("--population", type=int, default=100)
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--out", default=None)
    ap.add_argument("--paper", action="store_true",
                    help="the paper's budget and both GESP rules; Table 1 and the frame table")
    ap.add_argument("--with-ps", action="store_true", help="--paper: add the wall of death")
    ap.add_argument("--default-table-at", type=int, default=DEFAULT_FRAMES,
                    help="--paper --with-ps: also print the default table for the runs' first "
                         "this many frames (default 2 M)")
    ap.add_argument("--table-only", action="store_true",
                    help="--paper: print the tables of the finished seeds, run nothing")
    args = ap.parse_args()
    if args.paper:
        paper(args)
        return
    frames = args.frames or DEFAULT_FRAMES
    out = Path(args.out or ROOT / "runs" / "bench_lsystem")
    out.mkdir(parents=True, exist_ok=True)
    suite = {
        "name": "bench_lsystem", "base": str(CONFIGS / "lsystem_standard.yaml"),
        "seeds": list(range(args.seeds_from, args.seeds_from + args.seeds)),
        "axes": {"stopper": VARIANTS},
        "set": {"budget.steps": frames, "learner.population": args.population,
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
    budget = min(budget, float(frames))
    print_equal_compute_table(by, budget, args.seeds, args.population)
    print(f"\nsimulated frames (training): {sum(int(r.cum_steps[-1]) for r in runs):,}; "
          f"wall time {wall:.0f} s with {args.jobs} jobs")


def print_equal_compute_table(by: dict[str, list[RunData]], budget: float, n_seeds: int,
                              population: int) -> None:
    """The results table of the original experiment for the runs' first ``budget`` frames
    (Standard, problem-specific, GESP), next to the paper's values, with Mann-Whitney p.

    Reading a longer run's first ``budget`` frames gives exactly the run at that budget: the
    budget is checked only between generations and nothing else depends on it (tested in
    ``tests/test_experiment_modular2d.py``)."""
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

    print(f"\n## L-System, {n_seeds} seeds, {budget:,.0f} simulated frames per run "
          f"(population {population}); this run next to the paper's (30 seeds, 15000 s)\n")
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


# -- --paper ---------------------------------------------------------------------------------
def _arm_overrides(file: str) -> dict[str, Any]:
    """A config file's whole content as suite overrides (top-level keys replace the base's)."""
    data = yaml.safe_load((CONFIGS / file).read_text())
    return {k: v for k, v in data.items() if k not in ("name", "seed")}


def paper(args: argparse.Namespace) -> None:
    frames = args.frames or PAPER_FRAMES
    out = Path(args.out or ROOT / "runs" / "bench_lsystem_paper")
    out.mkdir(parents=True, exist_ok=True)
    arms = dict(PAPER_ARMS)
    if args.with_ps:
        arms = {"standard": arms["standard"], "problem_specific": PS_ARM,
                **{k: v for k, v in arms.items() if k != "standard"}}
    seeds = list(range(args.seeds_from, args.seeds_from + args.seeds))
    t0 = time.perf_counter()
    if not args.table_only:
        for seed in seeds:  # seed after seed: every finished seed has all its arms
            suite = {"name": "lsystem_paper", "base": str(CONFIGS / "lsystem_standard.yaml"),
                     "seeds": [seed],
                     "axes": {"stopper": {k: _arm_overrides(v) for k, v in arms.items()}},
                     "set": {"budget.steps": frames, "learner.population": args.population}}
            path = out / f"suite_seed{seed}.yaml"
            path.write_text(yaml.safe_dump(suite, sort_keys=False))
            ts = time.perf_counter()
            run_suite(path, out / "runs", jobs=args.jobs, progress=False)
            print(f"seed {seed}: {time.perf_counter() - ts:.0f} s", flush=True)
    wall = time.perf_counter() - t0
    print_paper_tables(out / "runs", list(arms), frames, args, wall)


def _done_seeds(runs: list[RunData], arms: list[str]) -> list[int]:
    done: dict[int, set[str]] = {}
    for r in runs:
        if r.status == "done":
            done.setdefault(r.seed, set()).add(r.labels.get("stopper", "?"))
    return sorted(s for s, a in done.items() if set(arms) <= a)


def print_paper_tables(runs_dir: Path, arms: list[str], frames: int, args: argparse.Namespace,
                       wall: float) -> None:
    runs = load_runs([runs_dir]) if runs_dir.exists() else []
    seeds = _done_seeds(runs, arms)
    if not seeds:
        print("no seed has finished every arm yet")
        return
    by: dict[str, list[RunData]] = {k: sorted((r for r in runs if r.labels.get("stopper") == k
                                               and r.seed in seeds), key=lambda r: r.seed)
                                    for k in arms}
    budget = float(frames)
    evals = {k: [r.evaluations_within(budget) for r in rs] for k, rs in by.items()}
    std = {r.seed: r.evaluations_within(budget) for r in by["standard"]}
    walls = {}
    for k, rs in by.items():
        vals = []
        for r in rs:
            s = Store.open(r.path)
            try:
                vals.append(float(s.meta().get("wall_seconds", np.nan)))
            finally:
                s.close()
        walls[k] = vals

    def frames_per(k: str) -> str:
        spent = sum(int(r.steps[:e].sum()) for r, e in zip(by[k], evals[k], strict=True))
        return f"{spent / max(sum(evals[k]), 1):.0f}"

    def ratio(k: str) -> str:
        if k == "standard":
            return "1"
        total = sum(evals[k]) / max(sum(evals["standard"]), 1)
        per = [e / std[r.seed] for r, e in zip(by[k], evals[k], strict=True) if std.get(r.seed)]
        return f"{total:.1f}x / {np.median(per):.1f}x"

    ours = {
        "generations completed": [median_iqr([float(generations_within(r, budget))
                                              for r in by[k]], ".4g") for k in arms],
        "evaluations incl. initial population": [median_iqr([float(e) for e in evals[k]], ".5g")
                                                 for k in arms],
        "evaluations vs Standard (totals / per-seed median)": [ratio(k) for k in arms],
        "frames per evaluation": [frames_per(k) for k in arms],
        "final best training f": [med_iqr([r.final_best(budget) for r in by[k]]) for k in arms],
        "final test f (last generation's best)": [med_iqr([last_test(r, budget) for r in by[k]])
                                                  for k in arms],
        "best test f over all generations": [med_iqr([best_test(r, budget) for r in by[k]])
                                             for k in arms],
    }
    head = " | ".join(arms)
    paper_head = " | ".join(f"paper: {['Standard', 'PS', 'GESP'][PAPER_COLUMN[k]]}" for k in arms)
    print(f"\n## L-System at the paper's Standard budget: {budget:,.0f} frames per run, "
          f"{len(seeds)} seeds ({', '.join(map(str, seeds))}), population {args.population}\n")
    print("Table 1 (this run | the paper's, 30 seeds, 15 000 s wall-clock budget; the paper's "
          "GESP column is the rule as its code ran)\n")
    print(f"| | {head} | {paper_head} |")
    print("|---" * (1 + 2 * len(arms)) + "|")
    for name, vals in ours.items():
        ref = [PAPER_TABLE1[name][PAPER_COLUMN[k]] for k in arms]
        print(f"| {name} | " + " | ".join(vals) + " | " + " | ".join(ref) + " |")
    print(f"| wall-clock per run [s] (this machine, --jobs {args.jobs}) | "
          + " | ".join(med_iqr(walls[k]) for k in arms) + " | "
          + " | ".join(("16 152 [15 766, 16 817]", "15 076 [11 930, 15 133]",
                        "15 262 [15 110, 15 469]")[PAPER_COLUMN[k]] for k in arms) + " |")
    print("\nBest-so-far training f at a frame budget (this run | the paper's)\n")
    cols = [f"{m / 1e6:g} M" for m in PAPER_FRAME_BUDGET]
    print("| arm | " + " | ".join(cols) + " | " + " | ".join(f"paper {c}" for c in cols) + " |")
    print("|---" * (1 + 2 * len(cols)) + "|")
    for k in arms:
        vals = [med_iqr([r.final_best(m) for r in by[k]]) if m <= budget else "(past budget)"
                for m in PAPER_FRAME_BUDGET]
        ref = [PAPER_FRAME_BUDGET[m][PAPER_COLUMN[k]] for m in PAPER_FRAME_BUDGET]
        print(f"| {k} | " + " | ".join(vals) + " | " + " | ".join(ref) + " |")
    print("\nTwo-sided Mann-Whitney (paper: GESP vs Standard p = 0.001 on the final test f, "
          "p = 0.28 on the best training f):")
    for a in arms:
        if a == "standard":
            continue
        lt = mann_whitney([last_test(r, budget) for r in by[a]],
                          [last_test(r, budget) for r in by["standard"]])
        tr = mann_whitney([r.final_best(budget) for r in by[a]],
                          [r.final_best(budget) for r in by["standard"]])
        print(f"  {a} vs standard: final test f p = {lt:.3g}; best training f p = {tr:.3g}")
    at = args.default_table_at
    if "problem_specific" in by and at < budget:
        print(f"\nThe default table, read off these runs' first {at:,} frames "
              "(the same as runs at that budget):")
        print_equal_compute_table({k: by[k] for k in VARIANTS}, float(at), len(seeds),
                                  args.population)
    print(f"\nwall time of this invocation: {wall:.0f} s; simulated training frames in the "
          f"table: {sum(int(min(r.cum_steps[-1], budget)) for rs in by.values() for r in rs):,}")


if __name__ == "__main__":
    main()
