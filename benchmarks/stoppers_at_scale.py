"""Stoppers at scale: the body-stopper benchmark at the configs' own sizes, as a resumable grid of
cells whose finished summaries are committed text rows.

``benchmarks/body_stoppers.py`` compares the stopping setups on shortened worlds (1 200-frame
episodes, about 9 Standard bodies per run). This grid runs its arms at the nested configs' own
episode lengths, with budgets that give a Standard run at least 25 bodies:

- ``2d``: configs/nested/lsystem_standard.yaml as it is (4 800-frame inner episodes, the final
  best body re-evaluated for 10 000 frames in test mode), 24 inner evaluations per body (3
  CMA-ES generations of 8), outer (2 + 4) ES, as body_stoppers.py; 10 seeds (0-9) per arm;
- ``arena``: configs/nested/arena_obstacles_standard.yaml as it is (300-step episodes), 20 inner
  evaluations per body (2 NIPES generations of 10), outer (2 + 4) ES; 5 seeds (0-4) per arm.

The run budget, in simulated steps, was fixed from the per-body cost before any arm ran. A
Standard body spends at most E * t_max steps: its E inner evaluations, each cut at t_max (a 2D
creature that falls back past x = 0 ends sooner, an arena episode always runs its 300 steps);
nothing else of a body is counted (the final re-evaluation and the audits are outside the
budget). The outer loop checks the budget between generations and counts a body when its
``cum_steps`` is within it, so a budget of 25 * E * t_max finishes at least 25 bodies:

- 2D: 25 * 24 * 4 800 = 2 880 000 frames, rounded up to **3 000 000** (26 full-length bodies);
- arena: 25 * 20 * 300 = **150 000** steps (exactly 25 bodies, every episode being full length).

Arms (``ARMS``: one line each, an arm of body_stoppers.py's ``arms`` plus dotted overrides on
top of it, ``DROP`` removing a key, so a risk-budget arm is one more line): ``standard``;
``gesp_paper`` / ``gesp_simple`` (GESP on every inner evaluation, the paper's / the simple
rule); ``inner+percentile`` and ``inner+rungs`` (the world's inner GESP plus
that body stopper, set as body_stoppers.py sets it, auditing every 4th halted body:
``nested.audit: {every: 4}``); ``best+inherit``: the world's best of these at toy scale
(``BEST``: body_stoppers.py's 10-seed tables, 2D ``gesp_simple`` 6.9x, arena ``inner+rungs``
1.07x) with ``nested.init: inherit`` (a body's first controller is its parent's best), and
``standard+inherit`` (inheritance without a stopper: which part of that saving is the stopper's),
``gesp_paper+risk+inherit`` (``gesp_paper+risk``, the one inner budget that held in 2D, with it)
and ``gesp_paper+risk+inherit+from0.5`` (the same, the walk started at grace 0.5 t_max; and
``gesp_paper+risk+from0.5`` without inheritance);
``gesp_simple+audit``: ``gesp_simple``'s run, bit for bit, with one stop in 40 audited (the
fixed knob's inner false-stop rate), and ``best+inherit+audit`` the same for ``best+inherit``;
the risk-budget arms ``gesp_simple+risk`` (the inner
GESP's grace moved by a 5 % budget from 0.2, auditing one stop in
``RISK_INNER_AUDIT_EVERY``), ``gesp_simple+risk+safe`` (the same, the walk started at the
ladder's conservative end, grace 0.9 t_max), ``gesp_paper+audit`` and ``gesp_paper+risk``
(the same on the paper's rule) and
``inner+percentile+risk`` (the body stopper's q moved by a 5 % budget).

A cell is (world, arm, seed). Running one runs its nested experiment in a scratch directory
outside the repository (``--work``, default ~/.cache/gesp-evo-bench/stoppers_at_scale; an
interrupted cell resumes there, a broken store is recreated), then appends ONE row to
``benchmarks/rows/stoppers_at_scale/<world>.csv`` (``--results``), flushed and fsynced, only
once the cell has finished. A cell with a row for its config digest (the sha256 of the cell's
resolved raw config: base file + world settings + arm + seed) is skipped; a row whose digest
differs from the cell's config now is *stale*: listed, never overwritten, left out of the tables
(delete its line to run the cell again). The stores are never committed: ``--verify ARM SEED``
re-runs one cell from its config into a fresh scratch directory and compares its row with the
committed one, every column but the wall time and the provenance (commit, version);
``--backfill`` fills a column added after rows were committed (``rows.ADDED``) from each cell's
store, recreating a store that is gone, every column the row had checked equal. The
digest covers the config, not the code: a row stands for the dynamics of its ``commit``, so a
change that renews a world's behaviour digests (tests/test_behaviour_hashes.py) means deleting
that world's rows and running its cells again.

A row holds what the tables need for any target: the ``best`` table's improvement points
(``cum_steps:fitness;...``), the audit steps spent as the run went (``cum_steps:cumulative``,
an audit counted at its body's ``cum_steps``; the body audits in ``audit_points``, the inner
audits in ``inner_audit_points``), the audits' pooled counts, wall seconds,
simulated steps, the commit and the package version. The tables (``--table``, from the rows
alone) are body_stoppers.py's, with its compound-savings method (``savings_target``, the same
function): target = Standard's final median best body (training fitness), T of a run = the steps
to its first best row at or above it (never = infinite; Standard's never = the whole budget),
savings = T_standard / median T of the arm. The column "savings counting audit steps" adds to
each run's T the audit steps it had spent by then (an audit is part of a stopper's price). Under
each table, each level's part of the saving: an arm's median T against the arm it builds on
(``reference_arm``: the inner GESP alone against Standard, a body stopper against the inner GESP
alone, ``init: inherit`` against the same arm without it, a risk budget against its fixed arm;
an arm with a stopper and ``init`` also against Standard with the same ``init``).

    python benchmarks/stoppers_at_scale.py --world 2d|arena|both [--arms A ...] [--seeds N]
        [--jobs N] [--work DIR] [--results DIR] [--set key=value ...]
    python benchmarks/stoppers_at_scale.py --cells | --table [--out FILE] [--into MARKDOWN]
        | --verify ARM SEED | --backfill [--jobs N]

Cells run arm by arm in the order given, the worlds alternating, seeds ascending. Measured cost
and the tables so far: docs/benchmarks.md, "Stoppers at scale". The code is the package
``benchmarks/at_scale``: ``arms`` (the arms, the cells' configs), ``rows``, ``grid`` (running and
verifying cells) and ``tables``; this file is its command line.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence
from pathlib import Path

HERE = Path(__file__).resolve().parent
if str(HERE) not in sys.path:  # the package at_scale beside this file
    sys.path.insert(0, str(HERE))

from at_scale.arms import ARMS, SEEDS, cell_config  # noqa: E402
from at_scale.grid import (  # noqa: E402
    DEFAULT_RESULTS,
    DEFAULT_WORK,
    Cell,
    backfill,
    cells_text,
    grid,
    run_grid,
    verify,
)
from at_scale.rows import NOT_COMPARED  # noqa: E402
from at_scale.tables import splice, tables_of  # noqa: E402

from gesp_evo.errors import GespEvoError  # noqa: E402
from gesp_evo.experiment.config import parse_override  # noqa: E402


def parse_args(argv: Sequence[str] | None) -> argparse.Namespace:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--world", choices=["2d", "arena", "both"], default="both")
    ap.add_argument("--arms", nargs="+", default=None, help=f"arms to run (known: {', '.join(ARMS)})")
    ap.add_argument("--seeds", type=int, default=None, help="seeds 0..N-1 (default: 2D 10, arena 5)")
    ap.add_argument("--jobs", type=int, default=1, help="cells at once (each serial inside)")
    ap.add_argument("--work", default=str(DEFAULT_WORK), help="scratch directory of the stores")
    ap.add_argument("--results", default=str(DEFAULT_RESULTS), help="directory of the rows")
    ap.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE",
                    help="override every cell's config (changes its digest; tests, tiny runs)")
    ap.add_argument("--cells", action="store_true", help="list the grid with done/pending")
    ap.add_argument("--table", action="store_true", help="the tables from the rows, run nothing")
    ap.add_argument("--out", default=None, help="with --table: also write them to this file")
    ap.add_argument("--into", default=None, metavar="MARKDOWN",
                    help="with --table: also put them between the marks in this file "
                         "(docs/benchmarks.md)")
    ap.add_argument("--backfill", action="store_true",
                    help="add the columns the rows files lack, derived from the cells' stores "
                         "(a cell whose store is gone is run again, --jobs at once)")
    ap.add_argument("--verify", nargs=2, metavar=("ARM", "SEED"), default=None,
                    help="re-run one cell in a fresh scratch directory, compare with its row")
    return ap.parse_args(argv)


def main(argv: Sequence[str] | None = None) -> int:
    args = parse_args(argv)
    worlds = ["2d", "arena"] if args.world == "both" else [args.world]
    extra = dict(parse_override(s) for s in args.overrides)
    arms = args.arms or list(ARMS)
    unknown = sorted(set(arms) - set(ARMS))
    if unknown:
        raise SystemExit(f"--arms: unknown arm(s) {', '.join(unknown)}; known: {', '.join(ARMS)}")
    seeds = None if args.seeds is None else {wn: args.seeds for wn in SEEDS}
    results, work = Path(args.results), Path(args.work)
    if args.verify:
        arm, seed = args.verify[0], int(args.verify[1])
        if len(worlds) != 1 or arm not in ARMS:
            raise SystemExit("--verify ARM SEED needs one --world and a known arm")
        diffs = verify(Cell(worlds[0], arm, seed, cell_config(worlds[0], arm, seed, extra)),
                       results, work)
        print("\n".join(diffs) if diffs else "the re-run row equals the committed one "
              f"(all columns but {', '.join(NOT_COMPARED)})")
        return 1 if diffs else 0
    if args.backfill:
        backfill(grid(worlds, list(ARMS), seeds, extra), results, work, args.jobs)
        return 0
    if args.cells:
        print(cells_text(grid(worlds, arms, seeds, extra), results))
        return 0
    if not args.table:
        run_grid(grid(worlds, arms, seeds, extra), results, work, args.jobs)
    text = tables_of(worlds, results, extra)
    if args.out:
        Path(args.out).write_text(text)
    if args.into:
        splice(Path(args.into), text)
    print("\n" + text)
    return 0


if __name__ == "__main__":
    try:
        sys.exit(main())
    except GespEvoError as exc:  # a bad config or store: one line, exit 2
        print(f"error: {exc}", file=sys.stderr)
        sys.exit(2)
