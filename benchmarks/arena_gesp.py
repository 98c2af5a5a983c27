"""GESP with NIPES on the paper's two exploration arenas at equal simulated steps.

For each arena (obstacles, hard race) and each arm (Standard: no stopper; GESP: t_grace = 0.2
t_max, the simple rule, reference updated after every evaluation), runs NIPES with the explore
experiment's parameters (``configs/arena/*_nipes_*.yaml``) for ``--steps`` control steps per seed,
then prints, per arena: evaluations done within the common budget and their ratio to Standard
(the paper's ratio *vs simulated time* is the comparable figure), steps per
evaluation, share stopped, the final IPOP population, the best eligible coverage (fraction of the
64 cells, median [IQR]) with the two-sided Mann-Whitney p of GESP vs Standard, and the paper's
values at the simulated-time checkpoint closest to the budget (docs/arena.md). Absolute coverage is
not comparable (different robot); the direction of the difference and the evaluation
ratio are.

    python benchmarks/arena_gesp.py [--seeds 5] [--steps 100000] [--jobs 2] [--out DIR]
                                    [--arenas obstacles hard_race]

The default (2 arenas x 2 arms x 5 seeds x 10^5 steps = 2 x 10^6 steps) takes about 20 minutes on
2 cores (~850 simulated steps per second per core); the paper-scale comparison is
``--seeds 30 --steps 750000`` (75 000 simulated seconds, the last checkpoint where the paper's
GESP runs were all still going). Runs go through the ordinary platform (``run_suite``), so
finished runs are kept in ``--out`` and re-running the script only adds what is missing.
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
from gesp_evo.analysis.summary import summarize_panel
from gesp_evo.experiment.store import Store
from gesp_evo.experiment.suite import run_suite

ROOT = Path(__file__).resolve().parents[1]
CONTROL_DT = 0.1  # simulated seconds per control step in both arenas

#: The original experiment's numbers (docs/arena.md): best coverage median [IQR] per simulated-seconds
#: checkpoint as (Standard, GESP, p), the evaluations ratio vs simulated time, and the mean
#: simulated steps per evaluation (30 s = 300 steps for Standard).
PAPER: dict[str, dict] = {
    "obstacles": {
        "checkpoints": {
            25_000: ("0.2812 [0.2656, 0.2812]", "0.2891 [0.2812, 0.2969]", "0.003"),
            50_000: ("0.2812 [0.2812, 0.2969]", "0.2969 [0.2812, 0.2969]", "0.006"),
            75_000: ("0.2812 [0.2812, 0.2969]", "0.2969 [0.2969, 0.3086]", "4e-4"),
        },
        "final": ("0.2969 [0.2852, 0.3086]", "0.2969 [0.2969, 0.3125]"),
        "ratio": "2.53 (range over time 2.09-2.58)",
        "steps_per_eval": {"standard": 300, "gesp": 112},
    },
    "hard_race": {
        "checkpoints": {
            25_000: ("0.2656 [0.2656, 0.2812]", "0.2812 [0.2812, 0.2812]", "6e-5"),
            50_000: ("0.2812 [0.2656, 0.2812]", "0.2812 [0.2812, 0.2930]", "0.002"),
            75_000: ("0.2812 [0.2812, 0.2812]", "0.2812 [0.2812, 0.2969]", "0.01"),
        },
        "final": ("0.2812 [0.2812, 0.2969]", "0.2812 [0.2812, 0.2969]"),
        "ratio": "3.06 (range over time 2.42-3.16)",
        "steps_per_eval": {"standard": 300, "gesp": 95},
    },
}

VARIANTS = {
    "standard": {"stopper": {"type": "never"}},
    "gesp": {"stopper": {"type": "gesp", "grace_fraction": 0.2, "rule": "simple"}},
}


def write_suite(out: Path, arenas: list[str], seeds: int, steps: int) -> Path:
    suite = {
        "name": "arena_gesp", "base": str(ROOT / "configs" / "arena" / "obstacles_nipes_standard.yaml"),
        "seeds": list(range(seeds)),
        "axes": {"arena": {a: {"task.arena": a} for a in arenas}, "stopper": VARIANTS},
        "set": {"budget.steps": steps},
    }
    out.mkdir(parents=True, exist_ok=True)
    path = out / "arena_gesp.yaml"
    path.write_text(yaml.safe_dump(suite, sort_keys=False))
    return path


def fmt(values: list[float]) -> str:
    """Coverage as ``median [IQR]`` plus the median in cells of the 8x8 grid."""
    v = [x for x in values if math.isfinite(x)]
    return median_iqr(v, ".4f") + (f" ({64 * float(np.median(v)):.1f} cells)" if v else "")


def final_popsize(run: RunData) -> int | None:
    """lambda of the last checkpoint (NIPES doubles it at each restart)."""
    store = Store.open(run.path)
    try:
        ck = store.last_checkpoint()
    finally:
        store.close()
    return None if ck is None else ck[1]["learner"].get("popsize")


def table(runs_dir: Path, arenas: list[str]) -> None:
    runs = load_runs([runs_dir])
    for arena in arenas:
        variants: dict[str, list[RunData]] = {}
        for r in runs:
            if r.labels.get("arena") == arena:
                variants.setdefault(r.labels["stopper"], []).append(r)
        if "standard" not in variants or "gesp" not in variants:
            print(f"\n## {arena}: missing runs, skipped")
            continue
        variants = {"standard": variants["standard"], "gesp": variants["gesp"]}
        budget, rows = summarize_panel(variants)
        paper = PAPER[arena]
        sim_s = budget * CONTROL_DT
        near = min(paper["checkpoints"], key=lambda c: abs(c - sim_s))
        p_std, p_gesp, p_p = paper["checkpoints"][near]
        std, gesp = rows
        p = mann_whitney(gesp.final_train, std.final_train)
        print(f"\n## {arena}: {len(variants['standard'])} seeds per arm, {budget:,.0f} simulated "
              f"steps each ({sim_s:,.0f} simulated s); paper values at {near:,} sim-s\n")
        print("| arm | evaluations (median) | ratio vs Standard (total / per-seed median) "
              "| paper ratio (vs sim time) | steps / evaluation (paper) | stopped "
              "| final lambda (median) | best coverage, median [IQR] | paper coverage |")
        print("|---|---|---|---|---|---|---|---|---|")
        for r, paper_cov in ((std, p_std), (gesp, p_gesp)):
            lams = [lam for lam in (final_popsize(x) for x in variants[r.variant]) if lam is not None]
            lam = f"{np.median(lams):.0f}" if lams else "n/a"
            ratio = "1.00" if r is std else f"{r.ratio_total:.2f} / {r.ratio_per_seed:.2f}"
            print(f"| {r.variant} | {np.median(r.evaluations):.0f} | {ratio} | "
                  f"{'1.00' if r is std else paper['ratio']} | {r.steps_per_eval:.0f} "
                  f"({paper['steps_per_eval'][r.variant]}) | {100 * r.stopped_share:.0f} % | {lam} | "
                  f"{fmt(r.final_train)} | {paper_cov} |")
        print(f"\nMann-Whitney p (GESP vs Standard, best coverage at equal steps): "
              f"{'n/a' if not math.isfinite(p) else f'{p:.3g}'}; paper at {near:,} sim-s: {p_p}")
        print(f"Paper, final (Standard 12 h wall cap, GESP 10 321 evaluations): "
              f"Standard {paper['final'][0]}, GESP {paper['final'][1]}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=5)
    ap.add_argument("--steps", type=int, default=100_000, help="simulated control steps per run")
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--arenas", nargs="+", default=["obstacles", "hard_race"], choices=sorted(PAPER))
    ap.add_argument("--out", default=str(ROOT / "runs" / "bench_arena"))
    args = ap.parse_args()
    out = Path(args.out)
    t0 = time.perf_counter()
    runs_dir = out / f"steps{args.steps}"  # runs of another budget are never mixed in
    suite = write_suite(runs_dir, args.arenas, args.seeds, args.steps)
    run_suite(suite, runs_dir, jobs=args.jobs, progress=True)
    table(runs_dir, args.arenas)
    print(f"\nwall time {time.perf_counter() - t0:.0f} s ({args.jobs} jobs)")


if __name__ == "__main__":
    main()
