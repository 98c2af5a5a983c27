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
committed one, every column but the wall time and the provenance (commit, version). The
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
        | --verify ARM SEED

Cells run arm by arm in the order given, the worlds alternating, seeds ascending. Measured cost
and the tables so far: docs/benchmarks.md, "Stoppers at scale".
"""

from __future__ import annotations

import argparse
import csv
import dataclasses
import hashlib
import importlib
import io
import json
import math
import multiprocessing as mp
import os
import shutil
import sqlite3
import subprocess
import sys
import tempfile
import threading
import time
from collections.abc import Iterable, Sequence
from concurrent.futures import Future, ProcessPoolExecutor
from pathlib import Path
from typing import Any

import numpy as np
import yaml

import gesp_evo
from gesp_evo.analysis.audit import false_stop_rate, wilson
from gesp_evo.analysis.runs import load_run
from gesp_evo.analysis.stats import mann_whitney, median_iqr
from gesp_evo.errors import GespEvoError
from gesp_evo.experiment.cells import run_cell
from gesp_evo.experiment.config import (
    anchor_paths,
    apply_overrides,
    parse_override,
    validate_experiment,
)
from gesp_evo.experiment.store import DB_NAME, Store
from gesp_evo.stopping.gesp import DEFAULT_GRACE_FRACTION
from gesp_evo.stopping.risk import LADDERS

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
if str(HERE) not in sys.path:  # the sibling benchmark, whose arms and savings method we share
    sys.path.insert(0, str(HERE))
bs = importlib.import_module("body_stoppers")

#: a Standard run finishes at least this many bodies within its budget (the module docstring)
MIN_BODIES = 25
SEEDS = {"2d": 10, "arena": 5}
#: the issue's acceptance targets of the compound savings
TARGETS = {"2d": 10.0, "arena": 4.0}
#: the acceptance's bound on every audited false-stop rate of an arm that meets its target
MAX_FALSE_STOPS = 0.05
#: the run budgets, simulated steps (the module docstring has the arithmetic)
BUDGETS = {"2d": 3_000_000, "arena": 150_000}
#: The compound arms (``inner+*``) put their body stopper over the simple-rule GESP in both
#: worlds. body_stoppers.py's 2D world keeps the paper rule inside (the nested configs' rule);
#: its tables showed the simple rule inside saving the most in 2D, and ``gesp_paper`` against
#: ``gesp_simple`` here measures the two rules at scale. The arena's inner GESP is the simple
#: rule already.
INNER_RULE = "simple"
#: the world's best arm at toy scale (body_stoppers.py's tables), the base of ``best+inherit``
BEST = {"2d": "gesp_simple", "arena": "inner+rungs"}
#: an arm's override value that removes the key (e.g. the knob a risk budget moves)
DROP = "<drop>"


class ByWorld(dict[str, Any]):
    """An arm's override value that differs between the worlds (``{world: value}``)."""


#: how often the inner risk arm audits a stop: every 20th in the arena; every 5th in 2D, where
#: each grace of 0.2 to 0.4 t_max lost about one audited solution in ten (the first four seeds
#: at every 20th), so a 5 % budget is reached only several settings up the ladder and 20 audits
#: per setting must come within a few generations for the walk to settle inside one run
RISK_INNER_AUDIT_EVERY = ByWorld({"2d": 5, "arena": 20})
#: name -> (an arm of body_stoppers.arms, or "best" for ``BEST``; dotted overrides on top of it,
#: ``DROP`` removing a key). A risk-budget arm is one more line, e.g.
#: ``"inner+percentile+risk": ("inner+percentile", {"nested.body_stopper.q": DROP,
#: "nested.body_stopper.risk": 0.05})``
ARMS: dict[str, tuple[str, dict[str, Any]]] = {
    "standard": ("standard", {}),
    "gesp_paper": ("gesp_paper", {}),
    "gesp_simple": ("gesp_simple", {}),
    "inner+percentile": ("inner+percentile", {}),
    "inner+rungs": ("inner+rungs", {}),
    "best+inherit": ("best", {"nested.init": "inherit"}),
    # inheritance without any stopper: which part of best+inherit's saving is GESP's
    "standard+inherit": ("standard", {"nested.init": "inherit"}),
    # the fixed rules' inner false-stop rates: their runs bit for bit, plus audits
    "gesp_simple+audit": ("gesp_simple", {"nested.inner_audit": {"every": 40}}),
    "gesp_paper+audit": ("gesp_paper", {"nested.inner_audit": {"every": 40}}),
    "best+inherit+audit": ("best", {"nested.init": "inherit", "nested.inner_audit": {"every": 40}}),
    # risk budgets (docs/stopping.md, "Risk budget"): the inner GESP's grace, the body's q. The
    # GESP arms walk from 0.2, written out: the ladder's start when they first ran (0.5 since)
    "gesp_simple+risk": ("gesp_simple", {"stopper.t_grace": DROP, "stopper.grace_fraction": 0.2,
                                         "stopper.risk": 0.05,
                                         "nested.inner_audit": {"every": RISK_INNER_AUDIT_EVERY}}),
    # the same budget, the walk started at the ladder's conservative end (grace 0.9 t_max)
    "gesp_simple+risk+safe": ("gesp_simple", {"stopper.t_grace": DROP,
                                              "stopper.grace_fraction": 0.9,
                                              "stopper.risk": 0.05,
                                              "nested.inner_audit": {"every": RISK_INNER_AUDIT_EVERY}}),
    # the budget on the paper's rule, which stops only below min(ref[t], ref[t - g]): on a curve
    # that goes up and down, an early peak of the reference alone does not stop an evaluation,
    # as it does under the simple rule's ref[t - g] (at every grace, in 2D)
    "gesp_paper+risk": ("gesp_paper", {"stopper.t_grace": DROP, "stopper.grace_fraction": 0.2,
                                       "stopper.risk": 0.05,
                                       "nested.inner_audit": {"every": RISK_INNER_AUDIT_EVERY}}),
    "inner+percentile+risk": ("inner+percentile", {"nested.body_stopper.q": DROP,
                                                   "nested.body_stopper.risk": 0.05}),
}
# the one inner budget that held in 2D, with inheritance (best+inherit's other part)
ARMS["gesp_paper+risk+inherit"] = ("gesp_paper", {**ARMS["gesp_paper+risk"][1],
                                                  "nested.init": "inherit"})
# the same, the walk started at grace 0.5 t_max: with inheritance the start 0.2 lost 6.7 % of its
# audited stops and 0.75 and 0.9 none of 124, so a start between them, climbing toward 0.2 only
# on its own audits
ARMS["gesp_paper+risk+inherit+from0.5"] = ("gesp_paper", {**ARMS["gesp_paper+risk+inherit"][1],
                                                          "stopper.grace_fraction": 0.5})
# and without inheritance: whether the start 0.5 is the better one there too
ARMS["gesp_paper+risk+from0.5"] = ("gesp_paper", {**ARMS["gesp_paper+risk"][1],
                                                  "stopper.grace_fraction": 0.5})
DEFAULT_WORK = Path.home() / ".cache" / "gesp-evo-bench" / "stoppers_at_scale"
#: committed (the repository ignores every ``results/`` directory, so not benchmarks/results)
DEFAULT_RESULTS = HERE / "rows" / "stoppers_at_scale"
#: the row's columns, in order
COLUMNS = ("arm", "seed", "digest", "budget", "direction", "bodies", "best", "best_points",
           "reeval", "halted", "audits", "audits_known", "false_stops", "regret_sum",
           "regret_max", "audit_steps", "audit_points", "inner_audits", "inner_audits_known",
           "inner_false_stops", "inner_audit_steps", "inner_audit_points", "steps", "wall_s",
           "commit", "version")
#: columns a verification does not compare: the wall time and the provenance
NOT_COMPARED = ("wall_s", "commit", "version")
Row = dict[str, str]


def world(name: str) -> Any:
    """The world at scale: body_stoppers.py's, at its base config's own episode length (no task
    override) and this grid's budget."""
    w = bs.WORLDS[name]
    cfg = yaml.safe_load((ROOT / w.base).read_text())
    scaled = dataclasses.replace(w, t_max=int(cfg["task"]["t_max"]), steps=BUDGETS[name], task={},
                                 inner_gesp={**w.inner_gesp, "rule": INNER_RULE})
    assert scaled.steps >= MIN_BODIES * scaled.inner * scaled.t_max, name
    return scaled


def arm_overrides(world_name: str, arm: str) -> list[dict[str, Any]]:
    """The arm's overrides of the base config, applied in order (its base arm, then its own)."""
    base, extra = ARMS[arm]
    w = world(world_name)
    return [bs.arms(w)[BEST[world_name] if base == "best" else base], _in_world(extra, world_name)]


def _in_world(value: Any, world_name: str) -> Any:
    """``value`` with every ``ByWorld`` in it replaced by the world's entry."""
    if isinstance(value, ByWorld):
        return value[world_name]
    if isinstance(value, dict):
        return {k: _in_world(v, world_name) for k, v in value.items()}
    return value


def cell_config(world_name: str, arm: str, seed: int,
                extra: dict[str, Any] | None = None) -> dict[str, Any]:
    """The cell's raw config: the base file, the world's settings, the arm, ``extra`` (``--set``),
    the seed and the cell's name."""
    w = world(world_name)
    data = yaml.safe_load((ROOT / w.base).read_text())
    data = anchor_paths(data, (ROOT / w.base).parent)
    data = apply_overrides(data, {"budget.steps": w.steps, "learner.mu": w.mu,
                                  "learner.lambda": w.lam, "nested.learner.popsize": w.popsize,
                                  "reevaluate.final_episodes": 1, **w.task})
    for ov in arm_overrides(world_name, arm):
        data = overlay(data, ov)
    data = apply_overrides(data, {**(extra or {}), "seed": seed})
    data["name"] = f"{world_name}__{arm}__seed{seed}"
    return data


def overlay(data: dict[str, Any], overrides: dict[str, Any]) -> dict[str, Any]:
    """``data`` with dotted ``overrides`` applied in order, a ``DROP`` value removing its key."""
    for key, value in overrides.items():
        if value == DROP:
            *path, last = key.split(".")
            data = apply_overrides(data, {})  # a copy
            node = data
            for part in path:
                node = node.get(part) or {}
            node.pop(last, None)
        else:
            data = apply_overrides(data, {key: value})
    return data


def digest(raw: dict[str, Any]) -> str:
    """The config digest of a cell: sha256 of its raw config as canonical JSON, 16 hex digits."""
    text = json.dumps(raw, sort_keys=True, separators=(",", ":"), default=str)
    return hashlib.sha256(text.encode()).hexdigest()[:16]


# -- rows ------------------------------------------------------------------------------------
def _num(x: float | None) -> str:
    """A number as text that reads back to the same float ('' for None)."""
    return "" if x is None else repr(float(x))


def points_text(points: Iterable[tuple[int, float]]) -> str:
    return ";".join(f"{int(c)}:{float(v)!r}" for c, v in points)


def points_of(text: str) -> list[tuple[int, float]]:
    return [(int(c), float(v)) for c, v in (p.split(":") for p in text.split(";") if p)]


def row_text(row: Row) -> str:
    """One CSV line (with its newline) of ``row``, columns in ``COLUMNS`` order."""
    buf = io.StringIO()
    csv.writer(buf, lineterminator="\n").writerow([row.get(c, "") for c in COLUMNS])
    return buf.getvalue()


def read_rows(path: Path) -> list[Row]:
    """The rows of a results file (none when it does not exist)."""
    if not path.is_file():
        return []
    with path.open(newline="") as f:
        return [dict(r) for r in csv.DictReader(f)]


def append_row(path: Path, row: Row) -> None:
    """Add ``row`` to the results file durably: a new file is written whole and renamed into
    place, an existing one gets one appended line, flushed and fsynced."""
    path.parent.mkdir(parents=True, exist_ok=True)
    if not path.is_file():
        tmp = path.with_suffix(".tmp")
        tmp.write_text(",".join(COLUMNS) + "\n" + row_text(row))
        with tmp.open("rb") as f:
            os.fsync(f.fileno())
        os.replace(tmp, path)
        return
    with path.open() as f:
        header = f.readline().rstrip("\n")
    if header != ",".join(COLUMNS):
        raise SystemExit(f"{path}: its columns are not this script's ({header!r}): a row "
                         f"appended now would not line up; rewrite its header first")
    with path.open("a") as f:
        f.write(row_text(row))
        f.flush()
        os.fsync(f.fileno())


def provenance() -> tuple[str, str]:
    """The git commit of the code (with ``-dirty`` when it has changes outside the results) and
    the package version."""
    try:
        head = subprocess.run(["git", "-C", str(ROOT), "rev-parse", "--short=12", "HEAD"],
                              capture_output=True, text=True, check=True).stdout.strip()
        dirty = subprocess.run(["git", "-C", str(ROOT), "status", "--porcelain", "--", ".",
                                ":!benchmarks/rows"], capture_output=True, text=True,
                               check=True).stdout.strip()
    except (OSError, subprocess.CalledProcessError):
        head, dirty = "unknown", ""
    return head + ("-dirty" if dirty else ""), gesp_evo.__version__


def inner_audit_summary(store: Store, direction: str) -> tuple[str, str, str, str, str]:
    """(inner audits, those with a best known, inner false stops, inner audit steps, their
    points ``cum_steps:cumulative``, each audit counted at its body's ``cum_steps``) when the
    run has an inner audit (``nested.inner_audit``), else empty."""
    audits = store.inner_audits()
    if not audits:
        return "", "", "", "", ""
    a = false_stop_rate(audits, direction, level="inner")
    return (str(len(audits)), str(a.n), str(a.false_stops),
            str(sum(int(x.steps) for x in audits)), spent_points(store, audits))


def spent_points(store: Store, audits: Sequence[Any]) -> str:
    """The audit steps as the run spent them, ``cum_steps:cumulative;...``: each audit counted
    at its body's ``cum_steps``, one point per body (the last cumulative value of its audits)."""
    at = {(b.generation, b.idx): b.cum_steps for b in store.bodies()}
    spent, last = 0, {}
    for x in audits:
        spent += int(x.steps)
        last[at[(x.generation, x.idx)]] = spent
    return ";".join(f"{c}:{v}" for c, v in sorted(last.items()))


def row_from_store(out: Path, arm: str, seed: int, dig: str, budget: int, audited: bool,
                   origin: tuple[str, str]) -> Row:
    """The summary row of the finished cell whose store is in ``out``."""
    r = load_run(out / DB_NAME)
    f = bs.facts(r, float(budget))
    with Store.open(out) as s:
        meta = s.meta()
        body_points = spent_points(s, s.audits())
        inner = inner_audit_summary(s, r.direction)
    a = false_stop_rate(f.audits, r.direction)
    row = {"arm": arm, "seed": str(seed), "digest": dig, "budget": str(budget),
           "direction": r.direction, "bodies": str(f.bodies), "best": _num(bs.best_at(f, budget)),
           "best_points": points_text(f.best_rows), "reeval": _num(f.reeval),
           "halted": str(f.halted), "steps": str(int(meta.get("steps") or 0)),
           "wall_s": f"{f.wall:.1f}", "commit": origin[0], "version": origin[1],
           "inner_audits": inner[0], "inner_audits_known": inner[1],
           "inner_false_stops": inner[2], "inner_audit_steps": inner[3],
           "inner_audit_points": inner[4]}
    if audited:
        row.update({"audits": str(len(f.audits)), "audits_known": str(a.n),
                    "false_stops": str(a.false_stops),
                    "regret_sum": _num(0.0 if a.regret_mean is None else a.regret_mean * a.n),
                    "regret_max": _num(a.regret_max), "audit_steps": str(f.audit_steps),
                    "audit_points": body_points})
    return row


def compare(new: Row, old: Row) -> list[str]:
    """The differences of two rows of one cell, one line each (none: they agree), every column
    but ``NOT_COMPARED``."""
    return [f"{c}: committed {old.get(c, '')!r}, re-run {new.get(c, '')!r}" for c in COLUMNS
            if c not in NOT_COMPARED and new.get(c, "") != old.get(c, "")]


# -- the grid ----------------------------------------------------------------------------------
@dataclasses.dataclass(frozen=True)
class Cell:
    """One cell of the grid and its config."""

    world: str
    arm: str
    seed: int
    raw: dict[str, Any]

    @property
    def digest(self) -> str:
        return digest(self.raw)

    @property
    def name(self) -> str:
        return f"{self.world}__{self.arm}__seed{self.seed}"


def grid(worlds: Sequence[str], arms: Sequence[str], seeds: dict[str, int] | None = None,
         extra: dict[str, Any] | None = None) -> list[Cell]:
    """The cells, arm by arm, the worlds alternating, seeds ascending."""
    n = seeds or SEEDS
    return [Cell(wn, arm, s, cell_config(wn, arm, s, extra))
            for arm in arms for wn in worlds for s in range(n[wn])]


def status(cell: Cell, rows: Sequence[Row]) -> str:
    """``done`` (a row for the cell's digest), ``stale`` (a row for another config) or
    ``pending``."""
    mine = [r for r in rows if r["arm"] == cell.arm and int(r["seed"]) == cell.seed]
    if any(r["digest"] == cell.digest for r in mine):
        return "done"
    return "stale" if mine else "pending"


def run_one(cell: Cell, out: Path, origin: tuple[str, str]) -> Row:
    """Run (or resume) the cell into ``out`` and return its row; a store that cannot be resumed
    is deleted and the cell begun anew."""
    try:
        run_cell(cell.name, cell.raw, {"arm": cell.arm}, str(out), False)
    except GespEvoError as exc:
        if not (out / DB_NAME).is_file():
            raise
        print(f"{cell.name}: its store does not resume ({exc}); recreating it", flush=True)
        shutil.rmtree(out)
        run_cell(cell.name, cell.raw, {"arm": cell.arm}, str(out), False)
    audited = (cell.raw.get("nested") or {}).get("audit") is not None
    return row_from_store(out, cell.arm, cell.seed, cell.digest,
                          int(cell.raw["budget"]["steps"]), audited, origin)


def scratch(work: Path, cell: Cell) -> Path:
    return work / cell.world / f"{cell.arm}__seed{cell.seed}__{cell.digest[:8]}"


def _bodies_so_far(out: Path) -> str:
    """How far a running cell is, read from its store without writing to it."""
    try:
        conn = sqlite3.connect(f"file:{out / DB_NAME}?mode=ro", uri=True, timeout=1)
        try:
            n = conn.execute("SELECT COUNT(*) FROM bodies").fetchone()[0]
        finally:
            conn.close()
        return f"{n} bodies"
    except sqlite3.Error:  # not created yet, or busy: progress only
        return "starting"


def _heartbeat(running: dict[str, tuple[float, Path]], stop: threading.Event,
               every: float) -> None:
    while not stop.wait(every):
        for name, (t0, out) in list(running.items()):
            print(f"  ... {name}: {time.time() - t0:.0f} s, {_bodies_so_far(out)}", flush=True)


def run_grid(cells: Sequence[Cell], results: Path, work: Path, jobs: int,
             heartbeat: float = 60.0) -> int:
    """Run every pending cell (``jobs`` at once, each serial inside), appending each one's row
    as it finishes; returns how many ran."""
    todo = []
    for c in cells:
        st = status(c, read_rows(results / f"{c.world}.csv"))
        if st == "stale":
            print(f"{c.name}: stale row (another config): not run; delete its line to rerun")
        elif st == "pending":
            todo.append(c)
    for c in todo:  # a bad config (an arm, a --set) fails here, before any cell runs
        validate_experiment(c.raw, c.name)
    print(f"{len(todo)} of {len(cells)} cells to run ({len(cells) - len(todo)} done or stale)",
          flush=True)
    origin, t_all = provenance(), time.time()
    running: dict[str, tuple[float, Path]] = {}
    stop = threading.Event()
    threading.Thread(target=_heartbeat, args=(running, stop, heartbeat), daemon=True).start()

    def finished(i: int, c: Cell, row: Row) -> None:
        append_row(results / f"{c.world}.csv", row)
        t0, _ = running.pop(c.name)
        print(f"[{i}/{len(todo)}] {c.name}: done in {time.time() - t0:.0f} s, {row['steps']} "
              f"steps, {row['bodies']} bodies (total {time.time() - t_all:.0f} s)", flush=True)

    try:
        if jobs == 1:
            for i, c in enumerate(todo, 1):
                running[c.name] = (time.time(), scratch(work, c))
                print(f"[{i}/{len(todo)}] {c.name}: running in {scratch(work, c)}", flush=True)
                finished(i, c, run_one(c, scratch(work, c), origin))
        else:
            _run_parallel(todo, work, jobs, origin, running, finished)
    finally:
        stop.set()
    return len(todo)


def _run_parallel(todo: Sequence[Cell], work: Path, jobs: int, origin: tuple[str, str],
                  running: dict[str, tuple[float, Path]], finished: Any) -> None:
    with ProcessPoolExecutor(jobs, mp_context=mp.get_context("spawn")) as pool:
        futures: dict[Future[Row], Cell] = {}
        for c in todo:
            running[c.name] = (time.time(), scratch(work, c))
            futures[pool.submit(run_one, c, scratch(work, c), origin)] = c
        from concurrent.futures import as_completed

        for i, fut in enumerate(as_completed(futures), 1):
            finished(i, futures[fut], fut.result())


def verify(cell: Cell, results: Path, work: Path) -> list[str]:
    """Re-run ``cell`` into a fresh scratch directory and compare its row with the committed one
    (the differences; none: it agrees). Raises SystemExit when there is no row to compare."""
    old = [r for r in read_rows(results / f"{cell.world}.csv")
           if r["arm"] == cell.arm and int(r["seed"]) == cell.seed]
    if not old:
        raise SystemExit(f"{cell.name}: no committed row to verify against")
    work.mkdir(parents=True, exist_ok=True)
    out = Path(tempfile.mkdtemp(prefix=f"verify-{cell.world}-", dir=work))
    print(f"{cell.name}: re-running into {out}", flush=True)
    new = run_one(cell, out / "run", provenance())
    return compare(new, old[-1])


# -- the tables, from the rows alone -----------------------------------------------------------
def facts_of(row: Row) -> Any:
    """body_stoppers.py's ``RunFacts`` of a row (its audits as counts only: ``audits`` empty)."""
    return bs.RunFacts(seed=int(row["seed"]), bodies=int(row["bodies"]),
                       reeval=float(row["reeval"]) if row["reeval"] else math.nan,
                       best_rows=points_of(row["best_points"]), audits=[],
                       audit_steps=int(row["audit_steps"] or 0), wall=float(row["wall_s"]),
                       direction=row["direction"], halted=int(row["halted"]))


def audit_spent(row: Row, t: float) -> float:
    """The audit steps (body and inner) a run had spent by the time it had simulated ``t``
    steps."""
    return sum(max([v for c, v in points_of(row.get(col) or "") if c <= t], default=0.0)
               for col in ("audit_points", "inner_audit_points"))


def _ints(rows: Sequence[Row], col: str) -> int:
    return sum(int(r[col]) for r in rows if r.get(col))


def _rate(k: int, n: int) -> str:
    if n == 0:
        return "no audit with a best known"
    low, high = wilson(k, n)
    return f"{k / n:.1%} [{low:.1%}, {high:.1%}] ({k}/{n})"


def _savings(t_std: float, t: float) -> str:
    return f"{t_std / t:.2f}x" if math.isfinite(t) else "never (median seed)"


def arm_t(rs: Sequence[Row], target: float, budget: float
          ) -> tuple[list[float], float, float]:
    """Each run's steps to ``target`` (inf: never), their median (never = infinite), and the
    median with each run's audit steps spent by then added."""
    ts = [bs.steps_to(facts_of(r), target, budget) for r in rs]
    t_aud = [t + audit_spent(r, t) if math.isfinite(t) else t for t, r in zip(ts, rs, strict=True)]
    return ts, bs.median_with_inf(ts), bs.median_with_inf(t_aud)


def audited_twin(arm: str) -> str | None:
    """The arm that runs ``arm``'s run bit for bit plus an inner audit (``gesp_simple`` ->
    ``gesp_simple+audit``), whose audits stand for ``arm``'s inner stops; None: there is none."""
    base, extra = ARMS.get(arm, (arm, {}))
    return next((a for a, (b, e) in ARMS.items() if a != arm and b == base
                 and "nested.inner_audit" in e
                 and {k: v for k, v in e.items() if k != "nested.inner_audit"} == extra), None)


def false_stops(arm: str, by: dict[str, list[Row]]) -> list[tuple[str, str | None, int, int]]:
    """Per level the arm stops at, ``(level, the arm whose audits count, false stops, audits
    with a best known)``: its body audits (an arm that halts bodies and audits none: unaudited),
    and its inner stops' (its own inner audits, else its audited twin's; no arm and 0 audits:
    unaudited)."""
    rs = by.get(arm, [])
    out: list[tuple[str, str | None, int, int]] = []
    body = [r for r in rs if r.get("audits")]
    if body:
        out.append(("body", arm, _ints(body, "false_stops"), _ints(body, "audits_known")))
    elif _ints(rs, "halted"):
        out.append(("body", None, 0, 0))
    if ARMS.get(arm, (arm, {}))[0] != "standard":
        src = arm if any(r.get("inner_audits") for r in rs) else audited_twin(arm)
        inn = [r for r in by.get(src or "", []) if r.get("inner_audits")]
        out.append(("inner", src if inn else None, _ints(inn, "inner_false_stops"),
                    _ints(inn, "inner_audits_known")))
    return out


def _judged(arm: str, by: dict[str, list[Row]], got: float, goal: float) -> tuple[bool, str]:
    """Whether the arm meets every part of the target (its saving, each audited false-stop rate
    within ``MAX_FALSE_STOPS``, a best body not significantly worse than Standard's), and the
    words that say so."""
    parts, fails = [], [] if got >= goal else [f"the saving is short by a factor {goal / got:.2f}"]
    for level, src, k, n in false_stops(arm, by):
        if n == 0:
            parts.append(f"{level} stops unaudited")
            fails.append(f"its {level} stops are unaudited")
            continue
        col = "inner_audits" if level == "inner" else "audits"
        seeds = sum(1 for r in by[src or arm] if r.get(col))
        where = "" if src == arm else f", audited on the same run by {src}"
        parts.append(f"{level} false stops {_rate(k, n)}{where} over {seeds} seeds")
        if k / n > MAX_FALSE_STOPS:
            fails.append(f"its {level} false-stop rate is over {MAX_FALSE_STOPS:.0%}")
    mine = [facts_of(r).reeval for r in by[arm]]
    std = [facts_of(r).reeval for r in by["standard"]]
    p = mann_whitney(mine, std)
    sign = 1.0 if by[arm][0]["direction"] == "maximize" else -1.0
    worse = p < 0.05 and sign * (float(np.nanmedian(mine)) - float(np.nanmedian(std))) < 0
    parts.append(f"best body {np.nanmedian(mine):.3g} against Standard's {np.nanmedian(std):.3g} "
                 f"(p {p:.2g}{', worse' if worse else ''})")
    if worse:
        fails.append("its best body is significantly worse than Standard's")
    return not fails, "; ".join(parts) + (": met" if not fails else ": not met, " + ", ".join(fails))


def verdict(world_name: str, by: dict[str, list[Row]], target: float, t_std: float,
            budget: float) -> str:
    """The acceptance target of the world's compound savings and how far the best arm is: the
    largest saving, and the largest whose every audited false-stop rate is within the bound
    and whose best body is not significantly worse than Standard's (an audited twin is judged
    through the arm whose run it repeats, with that arm's seeds)."""
    goal = TARGETS[world_name]
    head = (f"Target: compound savings >= {goal:g}x, every audited false-stop rate <= "
            f"{MAX_FALSE_STOPS:.0%}, a best body not significantly worse than Standard's.")
    twins = {audited_twin(a) for a in by}  # their savings are the runs they repeat
    best = {k: arm_t(rs, target, budget)[1:] for k, rs in by.items()
            if k != "standard" and k not in twins}
    reach = {k: v for k, v in best.items() if math.isfinite(v[0])}
    if not reach:
        return f"{head} No arm's median seed reaches Standard's target yet."
    judged = {k: _judged(k, by, t_std / reach[k][0], goal) for k in reach}

    def said(k: str) -> str:
        t, t_a = reach[k]
        return f"{k}, {t_std / t:.2f}x ({t_std / t_a:.2f}x counting audit steps): {judged[k][1]}"

    top = min(reach, key=lambda a: reach[a][0])
    out = f"{head} Largest saving: {said(top)}."
    if not judged[top][0]:
        safe = [k for k in reach if all(n and k_ / n <= MAX_FALSE_STOPS
                                        for _, _, k_, n in false_stops(k, by))]
        out += (f" Largest with every rate audited and within: "
                f"{said(min(safe, key=lambda a: reach[a][0]))}." if safe else
                " No arm whose median seed reaches the target has every rate audited and within.")
    return out


#: the knobs a risk budget walks (the ladders' in gesp_evo.stopping.risk)
_KNOBS = frozenset(ladder.knob for ladder in LADDERS.values())
#: the start other starts are set against: GESP's everyday grace, where the grid's first risk
#: arms walked from
EVERYDAY_START = {"grace_fraction": DEFAULT_GRACE_FRACTION}


def start_knob(arm: str) -> str | None:
    """``knob value`` of a risk arm whose walk starts elsewhere than ``EVERYDAY_START`` (None:
    not a risk arm, or one that starts there)."""
    extra = ARMS[arm][1]
    if not any(k.endswith(".risk") for k in extra):
        return None
    given = [(k.rsplit(".", 1)[1], v) for k, v in extra.items()
             if k.rsplit(".", 1)[1] in EVERYDAY_START and v != DROP
             and v != EVERYDAY_START[k.rsplit(".", 1)[1]]]
    return f"{given[0][0]} {given[0][1]:g}" if given else None


def _start_twin(arm: str) -> str | None:
    """The arm equal to ``arm`` but for the walk's start, which is ``EVERYDAY_START`` (None:
    ``arm`` starts there itself, or no such arm is in the grid)."""
    if start_knob(arm) is None:
        return None
    base, extra = ARMS[arm]
    everyday = {k: EVERYDAY_START.get(k.rsplit(".", 1)[1], v) for k, v in extra.items()}
    return next((a for a, (b, e) in ARMS.items() if a != arm and b == base and e == everyday),
                None)


def reference_arm(world_name: str, arm: str) -> tuple[str, str] | None:
    """The arm whose saving ``arm`` builds on, and what the ratio of the two measures (None:
    Standard, or an arm that repeats its reference's run, as ``gesp_simple+audit``)."""
    base, extra = ARMS[arm]
    if arm == "standard" or (base == arm and not arm.startswith("inner+")):
        return ("standard", "the inner level") if arm != "standard" else None
    risk = any(k.endswith(".risk") for k in extra)
    if "nested.inner_audit" in extra and not risk:  # the same run plus audits
        return None
    start = _start_twin(arm)
    if start is not None:  # the same budget from the everyday start
        return start, f"the walk's start at {start_knob(arm)}"
    if "nested.init" in extra:  # against the same arm without inheritance
        rest = {k: v for k, v in extra.items() if k != "nested.init"}
        same = BEST[world_name] if base == "best" else next(
            a for a, (b, e) in ARMS.items() if b == base and e == rest)
        return same, "init: inherit"
    if risk:
        return base, "the risk budget over the fixed knob"
    return f"gesp_{INNER_RULE}", "the body stopper over the inner GESP alone"


def references(world_name: str, arm: str) -> list[tuple[str, str]]:
    """Every arm ``arm``'s saving is split against: its ``reference_arm``, and for a stopping arm
    with an ``init`` the Standard arm of the same init (the stoppers' part under that init);
    none for an arm that repeats another's run."""
    ref = reference_arm(world_name, arm)
    out = [] if ref is None else [ref]
    base, extra = ARMS[arm]
    if ref is not None and base != "standard" and "nested.init" in extra:
        same = {"nested.init": extra["nested.init"]}
        out += [(a, f"the stoppers under init: {same['nested.init']}") for a, (b, e) in ARMS.items()
                if b == "standard" and e == same]
    return out


def levels(world_name: str, by: dict[str, list[Row]], target: float, t_std: float,
           budget: float) -> str:
    """Which part of each arm's saving each level gives: the ratio of its reference arm's median
    steps to the target over its own (Standard's is ``t_std``, as in the savings)."""
    med = {k: t_std if k == "standard" else arm_t(rs, target, budget)[1] for k, rs in by.items()}
    parts = []
    for k, ref in ((a, r) for a in ARMS if a in by for r in references(world_name, a)):
        if ref[0] not in by:
            continue
        a, b = med[ref[0]], med[k]
        r = ref[0]
        ratio = (f"{a / b:.2f}x" if math.isfinite(a) and math.isfinite(b) else
                 f"{r}'s median seed reaches the target, {k}'s does not" if math.isfinite(a) else
                 f"{k}'s median seed reaches the target, {r}'s does not" if math.isfinite(b) else
                 "neither's median seed reaches the target")
        parts.append(f"{ref[1]}, {k} against {r}: {ratio}")
    if not parts:
        return ""
    return ("Each level's part of the saving (the median steps to the target of the arm built on, "
            "over the arm's): " + "; ".join(parts) + ".")


def arm_line(arm: str, rs: Sequence[Row], std: Sequence[Row], target: float, t_std: float,
             budget: float, inner: bool) -> str:
    """One arm's line of the table (see the module docstring)."""
    fs = [facts_of(r) for r in rs]
    reeval = [f.reeval for f in fs]
    p = "-" if arm == "standard" else f"{mann_whitney(reeval, [facts_of(r).reeval for r in std]):.2g}"
    audited = [r for r in rs if r.get("audits")]
    rate = _rate(_ints(audited, "false_stops"), _ints(audited, "audits_known")) if audited else "-"
    known = _ints(audited, "audits_known")
    regret = (f"{sum(float(r['regret_sum']) for r in audited) / known:.3g} / "
              f"{max(float(r['regret_max']) for r in audited if r['regret_max']):.3g}"
              if known else "-")
    a_steps = f"{np.median([f.audit_steps for f in fs]):,.0f}" if audited else "-"
    ts, t_med, t_aud = arm_t(rs, target, budget)
    t_med = t_std if arm == "standard" else t_med
    saving = "1x (by definition)" if arm == "standard" else _savings(t_std, t_med)
    saving_a = "1x (no audits)" if arm == "standard" else _savings(t_std, t_aud)
    cells = [arm, str(len(rs)), median_iqr([f.bodies * 1e6 / budget for f in fs], ".1f"),
             median_iqr(reeval, ".3g"), p, f"{sum(f.halted for f in fs)}/{sum(f.bodies for f in fs)}",
             rate, regret, a_steps]
    if inner:
        inn = [r for r in rs if r.get("inner_audits")]
        cells += [_rate(_ints(inn, "inner_false_stops"), _ints(inn, "inner_audits_known"))
                  if inn else "-",
                  f"{np.median([int(r['inner_audit_steps']) for r in inn]):,.0f}" if inn else "-"]
    cells += [f"{np.median([f.wall for f in fs]):.0f}",
              f"{np.median([int(r['steps']) for r in rs]):,.0f}",
              f"{sum(map(math.isfinite, ts))}/{len(fs)}",
              "never" if not math.isfinite(t_med) else f"{t_med:,.0f}", saving, saving_a]
    return "| " + " | ".join(cells) + " |"


def table(world_name: str, rows: Sequence[Row], expected: dict[str, int] | None = None) -> str:
    """The markdown table of one world's rows (grouped by arm, in ``ARMS`` order, then any
    other); ``expected``: seeds per arm in the grid, for the line saying which cells are done."""
    w = bs.WORLDS[world_name]
    by: dict[str, list[Row]] = {}
    for r in sorted(rows, key=lambda r: int(r["seed"])):
        by.setdefault(r["arm"], []).append(r)
    keys = [k for k in ARMS if k in by] + sorted(k for k in by if k not in ARMS)
    if "standard" not in by:
        return f"### {world_name}: no Standard rows yet, nothing to compare with\n"
    budget = float(by["standard"][0]["budget"])
    std = by["standard"]
    target, t_std, never = bs.savings_target([facts_of(r) for r in std], budget)
    inner = any(r.get("inner_audits") for r in rows)
    done = ", ".join(f"{k} {len(by.get(k, []))}/{n}" for k, n in (expected or {}).items())
    head = ["arm", "seeds", "bodies / M steps", "best body, re-evaluated", "p vs standard",
            "halted bodies", "false-stop rate [95 % CI] (audits)", "regret mean / max",
            "audit steps / run"]
    head += ["inner false-stop rate [95 % CI] (audits)", "inner audit steps / run"] if inner else []
    head += ["wall s / run", "simulated steps / run", "reach target", "steps to target (median)",
             "compound savings", "savings counting audit steps"]
    label = {"2d": "2D"}.get(world_name, world_name)
    lines = [f"### At scale, {label}: {len(std)} Standard seeds, {budget:,.0f} simulated {w.unit} per "
             f"run, {w.inner} inner evaluations per body, (mu + lambda) = ({w.mu} + {w.lam})", ""]
    if done:
        lines += [f"Cells done (rows / grid): {done}.", ""]
    lines += [f"Target of the compound savings: Standard's final median best body, f = "
              f"{target:.4g} (training fitness). T_standard = {t_std:,.0f} {w.unit}: the median "
              f"over Standard's seeds of the steps to it, {never} of {len(std)} never reaching "
              f"it, counted as the budget. Savings = T_standard / the arm's median T (never = "
              f"infinite); counting audit steps, each run's T has its audit steps spent by then "
              f"added.", "", "| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    lines += [arm_line(k, by[k], std, target, t_std, budget, inner) for k in keys]
    lines += ["", verdict(world_name, by, target, t_std, budget)]
    part = levels(world_name, by, target, t_std, budget)
    lines += ["", part] if part else []
    return "\n".join(lines) + "\n"


# -- the command line --------------------------------------------------------------------------
def _cells_text(cells: Sequence[Cell], results: Path) -> str:
    lines, counts = [], {"done": 0, "pending": 0, "stale": 0}
    rows = {wn: read_rows(results / f"{wn}.csv") for wn in {c.world for c in cells}}
    for c in cells:
        st = status(c, rows[c.world])
        counts[st] += 1
        lines.append(f"{c.world:6} {c.arm:18} seed {c.seed}  {st}  {c.digest}")
    return "\n".join(lines + [", ".join(f"{v} {k}" for k, v in counts.items())])


def _tables(worlds: Sequence[str], results: Path, extra: dict[str, Any]) -> str:
    out = []
    for wn in worlds:
        cells = grid([wn], list(ARMS), extra=extra)
        rows = read_rows(results / f"{wn}.csv")
        current = {(c.arm, c.seed, c.digest) for c in cells}
        valid = [r for r in rows if (r["arm"], int(r["seed"]), r["digest"]) in current]
        out.append(table(wn, valid, {a: SEEDS[wn] for a in ARMS}))
    return "\n".join(out)


#: the lines around the tables in a markdown file that ``--into`` rewrites (docs/benchmarks.md)
MARKS = ("<!-- stoppers_at_scale --table: from here -->", "<!-- stoppers_at_scale --table: to here -->")


def splice(path: Path, text: str) -> None:
    """Replace what lies between ``MARKS`` in ``path`` with ``text`` (the file left as it was
    when it has not both marks, once each, in order)."""
    doc = path.read_text()
    start, end = (doc.find(m) for m in MARKS)
    if start < 0 or end < start or any(doc.count(m) != 1 for m in MARKS):
        raise SystemExit(f"--into {path}: it needs the lines {MARKS[0]!r} and {MARKS[1]!r}, "
                         "once each and in that order")
    head, tail = doc[:start + len(MARKS[0])], doc[end:]
    path.write_text(f"{head}\n\n{text.strip()}\n\n{tail}")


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
    if args.cells:
        print(_cells_text(grid(worlds, arms, seeds, extra), results))
        return 0
    if not args.table:
        run_grid(grid(worlds, arms, seeds, extra), results, work, args.jobs)
    text = _tables(worlds, results, extra)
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
