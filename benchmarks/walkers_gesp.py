"""Evolvable MuJoCo walkers (the example plugin's Hopper bodies) at equal compute: how many bodies
per million simulated steps GESP buys, alone and with the Optuna-pruner body stopper.

The plugin package in examples/plugins/ is imported from the checkout (nothing in gesp_evo/
names it). Every arm runs its package config (``hopper_gesp_optuna.yaml``: (2 + 4) bodies
outside, CMA-ES on each body's linear policy inside, 12 inner evaluations) on the same budget of
simulated steps, counting every inner evaluation; the arms differ only in stopping: none
(Standard), GESP on the inner evaluations (grace 20% of t_max), and GESP plus Optuna's
MedianPruner on each body's learning curve. Prints, per arm over the seeds, the bodies and
inner evaluations per million steps (median [Q1, Q3]), their ratio to Standard measured in this
run, and the best body's fitness, with two-sided Mann-Whitney p-values against Standard.

    python benchmarks/walkers_gesp.py [--seeds 10] [--steps 50000] [--out DIR]
"""

from __future__ import annotations

import argparse
import sys
import tempfile
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "examples" / "plugins"))

import gesp_evo_extras  # noqa: E402,F401  (registers the walker task and the pruner)

from gesp_evo.analysis.report import mann_whitney, median_iqr  # noqa: E402
from gesp_evo.experiment import Store, load_experiment, run_experiment  # noqa: E402

CONFIG = ROOT / "examples" / "plugins" / "gesp_evo_extras" / "configs" / "hopper_gesp_optuna.yaml"
ARMS: dict[str, dict[str, Any]] = {
    "standard": {"stopper": {"type": "never"}, "nested.body_stopper": None},
    "gesp": {"nested.body_stopper": None},
    "gesp+optuna": {},
}


def run_arm(arm: str, seed: int, steps: int, out: Path) -> dict[str, float]:
    cfg, raw = load_experiment(CONFIG, {**ARMS[arm], "seed": seed, "budget.steps": steps,
                                        "budget.generations": None,
                                        "reevaluate.final_episodes": 0})
    where = out / f"{arm}__seed{seed}"
    if not (where / "run.db").is_file():
        run_experiment(cfg, where, raw=raw, progress=False)
    with Store.open(where) as store:
        bodies = store.bodies()
    used = max(b["cum_steps"] for b in bodies)
    best = max(b["fitness"] for b in bodies if b["eligible"])
    inner = sum(b["inner_evaluations"] for b in bodies)
    return {"bodies": 1e6 * len(bodies) / used, "inner": 1e6 * inner / used, "best": best}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=10)
    ap.add_argument("--steps", type=int, default=50_000)
    ap.add_argument("--out", default=None, help="keep the runs here (default: a temp dir)")
    args = ap.parse_args()
    out = Path(args.out or tempfile.mkdtemp(prefix="walkers-gesp-"))
    results = {arm: [run_arm(arm, s, args.steps, out) for s in range(args.seeds)]
               for arm in ARMS}
    base = results["standard"]
    print(f"{args.seeds} seeds per arm, {args.steps:,} simulated steps per run; runs in {out}")
    print("| arm | bodies / M steps | ratio | inner evaluations / M steps | ratio | best body "
          "fitness | p (bodies) | p (best) |")
    print("|---|---|---|---|---|---|---|---|")
    for arm, rows in results.items():
        col = {k: [r[k] for r in rows] for k in ("bodies", "inner", "best")}
        ratio = {k: sum(col[k]) / sum(r[k] for r in base) for k in ("bodies", "inner")}
        p_bodies = mann_whitney(col["bodies"], [r["bodies"] for r in base])
        p_best = mann_whitney(col["best"], [r["best"] for r in base])
        print(f"| {arm} | {median_iqr(col['bodies'], '.0f')} | {ratio['bodies']:.2f} | "
              f"{median_iqr(col['inner'], '.0f')} | {ratio['inner']:.2f} | "
              f"{median_iqr(col['best'], '.1f')} | {p_bodies:.3g} | {p_best:.3g} |")


if __name__ == "__main__":
    main()
