"""Read runs as pandas DataFrames: evaluations, best-so-far curves, and for nested runs every
body and inner evaluation. ``gesp_evo.analysis.load`` reads only the stores (``run.db``).

    pip install "gesp-evo[analysis]"
    python examples/read_store.py RUN_OR_SUITE_DIR...

Each frame has the run's name, seed and labels (a suite's axes) as columns, so a comparison is
one ``groupby``; the same lines work in a notebook.
"""

from __future__ import annotations

import argparse

from gesp_evo.analysis import load


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("dirs", nargs="+", help="run or suite directories")
    args = ap.parse_args()
    runs = load(args.dirs)
    ev = runs.evaluations
    labels = list(runs.labels)  # the suite's axes, e.g. encoding and stopper
    print(f"{ev['run'].nunique()} runs, {len(ev)} evaluations, {int(ev['steps'].sum()):,} "
          f"simulated steps")
    by = labels or ["run"]
    table = ev.groupby(by).agg(evaluations=("fitness", "size"), steps=("steps", "sum"),
                               stopped=("outcome", lambda o: int((o == "stopped").sum())))
    best = runs.best_so_far.groupby(["run", *labels]).last()["best"]
    table["median best"] = best.groupby(by).median()
    print(table.to_string())
    if len(runs.bodies):
        b = runs.bodies
        print(f"nested: {len(b)} bodies, {len(runs.inner)} inner evaluations")
        for row in b.head(5).itertuples():
            print(f"  body g{row.generation}/{row.idx}: {row.outcome:<9} "
                  f"{row.inner_evaluations:>3} inner evaluations, learning curve ends at "
                  f"{row.curve_end:.3f}")


if __name__ == "__main__":
    main()
