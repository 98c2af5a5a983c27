"""Plug a stopping rule of your own into an experiment through the library API.

``Plateau`` (``examples/plateau.py``) stops an evaluation whose objective has not improved for
``patience`` steps. It is a problem-specific rule in the library's sense: it decides on the
evaluation's own curve, so a solution it stops stays eligible as the best. Any
``gesp_evo.stopping.Stopper`` works the same way: ``begin`` / ``report(t, f)`` / ``end``, with
``report`` cheap and ``end`` the only place state may change.

The store records the stopper (``plateau:Plateau``, ``patience=400``), so a run of this script
that is interrupted continues under the same rule with ``gesp-evo resume OUT``.

    python examples/custom_stopper.py [--steps 20000] [--out runs/example_custom_stopper]
"""

from __future__ import annotations

import argparse
from pathlib import Path

from plateau import Plateau

from gesp_evo.experiment import Store, load_experiment, run_experiment

ROOT = Path(__file__).resolve().parents[1]

__all__ = ["Plateau", "main"]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=100_000, help="simulated frames")
    ap.add_argument("--out", default="runs/example_custom_stopper")
    args = ap.parse_args()
    # 2D creatures: f is the distance walked, so a plateau means a creature that stopped moving
    cfg, _ = load_experiment(ROOT / "configs" / "modular2d" / "lsystem_standard.yaml", {
        "budget.steps": args.steps, "learner.population": 10, "reevaluate.each_generation": False,
    })
    summary = run_experiment(cfg, args.out, progress=False, stopper=Plateau(patience=400))
    with Store.open(summary.out_dir) as store:
        ev = store.evaluations()
    stopped = int((ev["outcome"] == "stopped").sum())
    print(f"{summary.evaluations} evaluations, {stopped} stopped by plateau, "
          f"best f = {summary.best_fitness}")


if __name__ == "__main__":
    main()
