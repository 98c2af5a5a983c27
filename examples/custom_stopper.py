"""Plug a stopping rule of your own into an experiment through the library API.

``Plateau`` stops an evaluation whose objective has not improved for ``patience`` steps. It is
a problem-specific rule in the library's sense: it decides on the evaluation's own curve, so a
solution it stops stays eligible as the best. Any ``gesp_evo.stopping.Stopper`` works the same
way: ``begin`` / ``report(t, f)`` / ``end``, with ``report`` cheap and ``end`` the only place
state may change.

    python examples/custom_stopper.py [--steps 20000] [--out runs/example_custom_stopper]
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path
from typing import Any

from gesp_evo.experiment.config import load_experiment
from gesp_evo.experiment.runner import run_experiment
from gesp_evo.experiment.store import Store
from gesp_evo.stopping import Stopper

ROOT = Path(__file__).resolve().parents[1]


class Plateau(Stopper):
    """Stop after ``patience`` steps without a new best value of ``f``."""

    name = "plateau"
    eligible_when_stopped = True

    def __init__(self, patience: int) -> None:
        super().__init__("maximize")
        self.patience = patience
        self._best = -math.inf
        self._since = 0

    def begin(self) -> None:
        self._best, self._since = -math.inf, 0

    def report(self, t: int, f: float, info: Any = None) -> bool:
        if f > self._best:
            self._best, self._since = f, 0
            return False
        self._since += 1
        return self._since >= self.patience


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--steps", type=int, default=100_000, help="simulated frames")
    ap.add_argument("--out", default="runs/example_custom_stopper")
    args = ap.parse_args()
    # 2D creatures: f is the distance walked, so a plateau means a creature that stopped moving
    cfg, raw = load_experiment(ROOT / "configs" / "modular2d" / "lsystem_standard.yaml", {
        "budget.steps": args.steps, "learner.population": 10, "reevaluate.each_generation": False,
    })
    summary = run_experiment(cfg, raw, args.out, progress=False, stopper=Plateau(patience=400))
    with Store.open(summary.out_dir) as store:
        ev = store.evaluations()
    stopped = int((ev["outcome"] == "stopped").sum())
    print(f"{summary.evaluations} evaluations, {stopped} stopped by plateau, "
          f"best f = {summary.best_fitness}")


if __name__ == "__main__":
    main()
