"""Run a nested experiment through the library API: L-System bodies evolved outside, each body's
oscillators learned by a fresh CMA-ES inside, GESP on every inner evaluation and on each body's
learning curve.

With ``--no-gain RATIO`` the body stopper is given from Python instead
(``run_experiment(..., body_stopper=NoGain(ratio=RATIO))``): the store records it, so an
interrupted run continues under it with ``gesp-evo resume OUT``.

    python examples/nested_experiment.py [--frames 400000] [--no-gain 0.5] [--out runs/example_nested]
"""

from __future__ import annotations

import argparse
from pathlib import Path

from gesp_evo.experiment import load_experiment, run_experiment
from gesp_evo.stopping.body import NoGain

ROOT = Path(__file__).resolve().parents[1]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--frames", type=int, default=400_000, help="total simulated frames")
    ap.add_argument("--inner", type=int, default=16, help="inner evaluations per body")
    ap.add_argument("--no-gain", type=float, metavar="RATIO",
                    help="give the body stopper NoGain(ratio=RATIO) from Python")
    ap.add_argument("--out", default="runs/example_nested")
    args = ap.parse_args()
    cfg, raw = load_experiment(ROOT / "configs" / "nested" / "lsystem_gesp_two_level.yaml", {
        "budget.steps": args.frames, "nested.budget.evaluations": args.inner,
        "learner.mu": 3, "learner.lambda": 6, "reevaluate.final_episodes": 0,
    })
    body = None if args.no_gain is None else NoGain(ratio=args.no_gain)
    summary = run_experiment(cfg, args.out, raw=raw, progress=False, body_stopper=body)
    print(f"{summary.evaluations} bodies, {summary.steps:,} simulated frames, "
          f"best body f = {summary.best_fitness:.3f}; store: {summary.out_dir / 'run.db'}")


if __name__ == "__main__":
    main()
