"""Read a run's store: the evaluations, and for a nested run every body's learning curve and
inner evaluations. The analysis reads nothing else.

    python examples/read_store.py RUN_DIR
"""

from __future__ import annotations

import argparse

import numpy as np

from gesp_evo.experiment.store import Store


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("run_dir")
    args = ap.parse_args()
    store = Store.open(args.run_dir)
    try:
        meta = store.meta()
        ev = store.evaluations()
        print(f"{meta['name']}: {len(ev['fitness'])} evaluations, {int(ev['steps'].sum()):,} "
              f"simulated steps, status {meta['status']}")
        outcomes, counts = np.unique(ev["outcome"], return_counts=True)
        print("outcomes:", dict(zip(outcomes.tolist(), counts.tolist(), strict=True)))
        best = store.best_genome()
        if best is not None:
            print(f"best eligible f = {best[0]:.4g}")
        bodies = store.bodies()
        if bodies:
            inner = store.inner_evaluations()
            print(f"nested: {len(bodies)} bodies, {len(inner['fitness'])} inner evaluations")
            for b in bodies[:5]:
                curve = b["learning_curve"]
                print(f"  body g{b['generation']}/{b['idx']}: {b['outcome']:<9} "
                      f"{b['inner_evaluations']:>3} inner evaluations, learning curve ends at "
                      f"{curve[-1]:.3f}")
    finally:
        store.close()


if __name__ == "__main__":
    main()
