"""Which stopper for bodies? Nested runs at equal simulated steps, one arm per stopping setup.

Two worlds, each from one base config of the repository, shortened so that a grid of 10 seeds
x 11 arms fits a few CPU-hours (the configs' own sizes need days; the scale was fixed from
runtime alone, before any arm was run):

- ``2d``: L-System bodies on the paper's rough terrain (configs/nested/lsystem_standard.yaml, a
  fresh CMA-ES with popsize 8 per body) with inner episodes of 1200 frames instead of 4800 (the
  final re-evaluation 2400 instead of 10000), 24 inner evaluations (3 CMA-ES generations) per
  body, 250 000 frames per run: about 9 Standard bodies;
- ``arena``: wheeled bodies in the obstacles arena (configs/nested/arena_obstacles_standard.yaml,
  50 solver iterations, a fresh NIPES with popsize 10 per body) with inner episodes of 150
  steps instead of 300, 20 inner evaluations (2 NIPES generations) per body, 24 000 steps per
  run: about 8 Standard bodies.

Both with an outer (2 + 4) ES: 2 random bodies, then 4 offspring per generation.

Arms (the same in both worlds; ``inner`` is the world's inner GESP: t_grace 130 frames and the
paper's rule in 2D, grace 0.2 t_max and the simple rule in the arena, as the base configs):

- ``standard``: no stopping at either level;
- ``gesp_paper`` / ``gesp_simple``: GESP on every inner evaluation, paper rule / simple rule;
- ``inner+<body stopper>``: the inner GESP plus a body stopper on each body's learning curve
  (t = inner evaluation, f = best eligible inner fitness so far), with grace = a quarter of the
  inner budget (E/4) wherever the rule has one, set before any run: ``gesp`` (grace_fraction
  0.25, paper rule), ``no_progress`` (window E/4), ``no_gain`` (ratio 0.5, grace E/4),
  ``percentile`` (q 25, startup 5, warmup E/4), ``median`` (startup 5, warmup E/4), ``rungs``
  (min_resource = one inner generation, eta 3);
- ``simple+gesp``, ``simple+percentile`` (2D only, where the inner GESP above is the paper's
  rule): the simple-rule inner GESP plus that body stopper, added after the first full grid;
- the follow-up's combination (open-ended inner learning): ``share+no_gain`` (``nested.budget:
  {share: 0.05}`` alone, no evaluation count, no_gain with ratio 0.5) and ``share+gesp`` (the
  share plus E evaluations, GESP's curve needs a t_max; whichever ends the body first), both
  with the grace "1 % of the cap" converted to inner evaluations:
  ``max(1, round(0.01 * share * budget / t_max))`` (the cap counts steps, these curves count
  inner evaluations; at these budgets it is 1 evaluation).

Every body-stopper arm audits every 4th halted body (``nested.audit: {every: 4}``): it learns on
in shadow to the end of its inner budget, outside the budget and outside evolution.

Per arm (``--out``/<world>.md, also printed):

- bodies per M simulated steps: bodies that finished within the budget (median [IQR] over
  seeds; the outer loop checks the budget between generations, so a run overshoots by up to a
  generation and the overshoot is not counted);
- best body, re-evaluated: the final best body's controller re-run once without stopping (2D:
  10000 frames in test mode; arena: one 300-step episode), median [IQR], and the two-sided
  Mann-Whitney U p against Standard (scipy; alpha 0.01);
- false-stop rate: audits of all seeds pooled (``gesp_evo.analysis.audit.false_stop_rate``),
  with its 95 % Wilson interval; audit steps per run (median; not in the budget);
- wall seconds per run (median; the store's ``wall_seconds``);
- compound savings. The target is Standard's final median best body: the median over Standard's
  seeds of the best body fitness (the ``best`` table, training fitness) at the budget. For every
  run, T = the ``cum_steps`` of its first ``best`` row at or above the target within the budget,
  and T = infinity ("never") when it does not reach it. An arm's T is the median over its seeds
  with never counted as infinite (so an arm where half or more of the seeds never reach it has
  no finite T); its savings = T_standard / T. Standard's own T_standard is the same median over
  its seeds, but a Standard seed that never reaches the target counts as the whole budget (it
  spent that much without reaching it): with an even number of seeds half of them end below
  the median, and infinity there would leave nothing to compare with. Counting them as the
  budget makes T_standard, and so every arm's savings, smaller: the conservative choice. Also
  shown: the share of seeds that reach the target.

The grid runs as one suite per world (``run_suite``): finished runs are kept, an interrupted one
resumes, so the benchmark may be stopped and restarted at will, e.g. one world per invocation.

    python benchmarks/body_stoppers.py [--quick] [--world 2d|arena|both] [--out DIR] [--jobs N]
                                       [--seeds N] [--arms A B ...] [--table-only]

Full mode: 10 seeds per arm (0-9). ``--quick``: seeds 0-1 of the same grid (all arms, same
budgets), so its runs are the first cells of the full grid and a later full run only adds seeds;
two seeds show every column but are far too few for a p below 0.01. Wall times measured on a
shared 2-core machine: docs/benchmarks.md, "Body stoppers".
"""

from __future__ import annotations

import argparse
import hashlib
import math
import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from gesp_evo.analysis.audit import false_stop_rate
from gesp_evo.analysis.runs import RunData, load_runs
from gesp_evo.analysis.stats import mann_whitney, median_iqr
from gesp_evo.errors import StoreError
from gesp_evo.experiment.store import Store
from gesp_evo.experiment.suite import run_suite
from gesp_evo.stopping import STOPPED
from gesp_evo.stopping import sign as direction_sign

ROOT = Path(__file__).resolve().parents[1]
AUDIT_EVERY = 4
SHARE = 0.05
QUICK_SEEDS = 2
FULL_SEEDS = 10
#: body stoppers also run over the simple-rule inner GESP, where the world's inner GESP is not
#: already the simple rule (2D): added after the first grid showed the simple rule inside saves
#: the most there, to see whether a body stopper adds to it
SIMPLE_PLUS = ("gesp", "percentile")


@dataclass(frozen=True)
class World:
    """One world of the benchmark: its base config and its budgets."""

    base: str
    t_max: int
    inner: int  # inner evaluations per body (E)
    popsize: int  # inner learner's population: one inner generation
    steps: int  # simulated steps per run
    mu: int
    lam: int
    inner_gesp: dict[str, Any]  # the world's inner GESP (the body-stopper arms use it)
    gesp_paper: dict[str, Any]
    gesp_simple: dict[str, Any]
    unit: str  # what a step is called
    task: dict[str, Any]  # the task's overrides (its shorter episodes)


WORLDS = {
    "2d": World(base="configs/nested/lsystem_standard.yaml", t_max=1200, inner=24, popsize=8,
                steps=250_000, mu=2, lam=4,
                inner_gesp={"type": "gesp", "t_grace": 130, "rule": "paper"},
                gesp_paper={"type": "gesp", "t_grace": 130, "rule": "paper"},
                gesp_simple={"type": "gesp", "t_grace": 130, "rule": "simple"}, unit="frames",
                task={"task.t_max": 1200, "task.reeval_t_max": 2400}),
    "arena": World(base="configs/nested/arena_obstacles_standard.yaml", t_max=150, inner=20,
                   popsize=10, steps=24_000, mu=2, lam=4,
                   inner_gesp={"type": "gesp", "grace_fraction": 0.2, "rule": "simple"},
                   gesp_paper={"type": "gesp", "grace_fraction": 0.2, "rule": "paper"},
                   gesp_simple={"type": "gesp", "grace_fraction": 0.2, "rule": "simple"},
                   unit="steps", task={"task.t_max": 150}),
}


def share_grace(w: World) -> int:
    """The follow-up's grace, 1 % of the share cap, in inner evaluations (at least 1)."""
    return max(1, round(0.01 * SHARE * w.steps / w.t_max))


def arms(w: World, audit_every: int = AUDIT_EVERY) -> dict[str, dict[str, Any]]:
    """Every arm's overrides of the base config (see the module docstring); the body-stopper
    arms audit every ``audit_every``-th halted body."""
    e, g = w.inner, w.inner // 4
    fixed = {"nested.budget": {"evaluations": e}}
    body = {
        "gesp": {"type": "gesp", "grace_fraction": 0.25, "rule": "paper"},
        "no_progress": {"type": "no_progress", "window": g},
        "no_gain": {"type": "no_gain", "ratio": 0.5, "grace": g},
        "percentile": {"type": "percentile", "q": 25, "startup": 5, "warmup": g},
        "median": {"type": "median", "startup": 5, "warmup": g},
        "rungs": {"type": "rungs", "min_resource": w.popsize, "eta": 3},
    }
    audit = {"nested.audit": {"every": audit_every}}
    out: dict[str, dict[str, Any]] = {
        "standard": {"stopper": {"type": "never"}, **fixed},
        "gesp_paper": {"stopper": w.gesp_paper, **fixed},
        "gesp_simple": {"stopper": w.gesp_simple, **fixed},
    }
    for name, spec in body.items():
        out[f"inner+{name}"] = {"stopper": w.inner_gesp, **fixed, "nested.body_stopper": spec,
                                **audit}
    if w.inner_gesp != w.gesp_simple:  # the simple rule inside, then a body stopper on top
        for name in SIMPLE_PLUS:
            out[f"simple+{name}"] = {"stopper": w.gesp_simple, **fixed,
                                     "nested.body_stopper": body[name], **audit}
    sg = share_grace(w)
    out["share+no_gain"] = {"stopper": w.inner_gesp, "nested.budget": {"share": SHARE},
                            "nested.body_stopper": {"type": "no_gain", "ratio": 0.5, "grace": sg},
                            **audit}
    out["share+gesp"] = {"stopper": w.inner_gesp, "nested.budget": {"share": SHARE, "evaluations": e},
                         "nested.body_stopper": {"type": "gesp", "t_grace": sg}, **audit}
    return out


def suite_file(world: str, w: World, seeds: Sequence[int], arm_names: Sequence[str] | None,
               out: Path, extra: dict[str, Any] | None = None,
               audit_every: int = AUDIT_EVERY) -> Path:
    """Write the world's suite YAML (one axis ``arm``) into ``out`` and return its path;
    ``extra``: more overrides of every cell (the tests shrink the world with it)."""
    all_arms = arms(w, audit_every)
    chosen = {k: v for k, v in all_arms.items() if arm_names is None or k in arm_names}
    suite = {
        "name": f"body_stoppers_{world}", "base": str(ROOT / w.base), "seeds": list(seeds),
        "axes": {"arm": chosen},
        "set": {"budget.steps": w.steps, "learner.mu": w.mu, "learner.lambda": w.lam,
                "nested.learner.popsize": w.popsize, "reevaluate.final_episodes": 1,
                **w.task, **(extra or {})},
    }
    # one file per arm selection: invocations with different --arms may run at the same time
    tag = "" if arm_names is None else "_" + hashlib.sha1(
        " ".join(sorted(chosen)).encode()).hexdigest()[:8]
    path = out / f"suite_{world}{tag}.yaml"
    path.write_text(yaml.safe_dump(suite, sort_keys=False))
    return path


@dataclass
class RunFacts:
    """What the table needs of one run, read from its store."""

    seed: int
    bodies: int  # within the budget
    reeval: float  # the final best body, re-evaluated without stopping
    best_rows: list[tuple[int, float]]  # the ``best`` table: (cum_steps, fitness)
    audits: list[dict[str, Any]]
    audit_steps: int
    wall: float
    direction: str
    halted: int  # bodies the body stopper halted (within the budget)


def facts(r: RunData, budget: float) -> RunFacts:
    s = Store.open(r.path)
    try:
        meta = s.meta()
        rows = [(int(c), float(f)) for c, f in
                s.conn.execute("SELECT cum_steps, fitness FROM best ORDER BY rowid")]
        audits = s.audits()
        bodies = [b for b in s.bodies() if b["cum_steps"] <= budget]
    finally:
        s.close()
    halted = sum(1 for b in bodies if b["outcome"] == STOPPED)
    return RunFacts(seed=r.seed, bodies=len(bodies),
                    reeval=r.reeval_final[0] if r.reeval_final else math.nan,
                    best_rows=rows, audits=audits, audit_steps=int(meta.get("audit_steps") or 0),
                    wall=float(meta.get("wall_seconds") or math.nan), direction=r.direction,
                    halted=halted)


def best_at(f: RunFacts, budget: float) -> float:
    """The best body fitness within ``budget`` steps (NaN before any)."""
    vals = [v for c, v in f.best_rows if c <= budget]
    return vals[-1] if vals else math.nan


def steps_to(f: RunFacts, target: float, budget: float) -> float:
    """The cum_steps of the first best row at or above ``target`` within the budget (inf: never)."""
    sign = direction_sign(f.direction)
    for c, v in f.best_rows:
        if c > budget:
            break
        if sign * v >= sign * target:
            return float(c)
    return math.inf


def _med(values: Sequence[float]) -> str:
    return f"{np.median(values):.3g}" if len(values) else "-"


def median_with_inf(values: Sequence[float]) -> float:
    """The median, infinite values included (inf when half or more of them are)."""
    v = sorted(values)
    if not v:
        return math.nan
    n = len(v)
    mid = v[n // 2] if n % 2 else (v[n // 2 - 1] + v[n // 2]) / 2
    return float(mid)


def savings_target(std: Sequence[RunFacts], budget: float) -> tuple[float, float, int]:
    """The compound savings' target, Standard's final median best body; T_standard, the median
    over Standard's seeds of the steps to it with a seed that never gets there counted as the
    whole budget; and how many of Standard's seeds never get there (the module docstring)."""
    target = float(np.median([best_at(f, budget) for f in std]))
    std_t = [steps_to(f, target, budget) for f in std]
    t_std = float(np.median([min(t, budget) for t in std_t]))  # never: the whole budget
    return target, t_std, len(std_t) - sum(map(math.isfinite, std_t))


def table(world: str, w: World, runs: list[RunData]) -> str:
    """The markdown table of one world's runs (grouped by their ``arm`` label)."""
    budget = float(w.steps)
    order = list(arms(w))
    by: dict[str, list[RunFacts]] = {}
    for r in sorted(runs, key=lambda r: r.seed):
        by.setdefault(r.labels["arm"], []).append(facts(r, budget))
    keys = [k for k in order if k in by]
    if "standard" not in by:
        raise SystemExit(f"{world}: no standard runs yet, nothing to compare with")
    std = by["standard"]
    target, t_std, std_never = savings_target(std, budget)
    std_reeval = [f.reeval for f in std]
    lines = [
        f"### {world}: {len(std)} Standard seeds, {budget:,.0f} simulated {w.unit} per run, "
        f"{w.inner} inner evaluations per body (share arms: {SHARE:.0%} cap = "
        f"{SHARE * budget:,.0f} {w.unit} per body), (mu + lambda) = ({w.mu} + {w.lam})",
        "",
        f"Target of the compound savings: Standard's final median best body, f = {target:.4g} "
        f"(training fitness, `best` table). T_standard = {t_std:,.0f} {w.unit}: the median over "
        f"Standard's seeds of the steps to it, {std_never} "
        f"of {len(std)} never reaching it, counted as the budget. Compound savings = "
        f"T_standard / T of the arm (its median, never = infinite).",
        "",
        "| arm | seeds | bodies / M steps | best body, re-evaluated | p vs standard | "
        "halted bodies | false-stop rate [95 % CI] (audits) | audit steps / run | wall s / run | "
        "reach target | steps to target (median) | compound savings |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for k in keys:
        fs = by[k]
        bodies = [f.bodies * 1e6 / budget for f in fs]
        reeval = [f.reeval for f in fs]
        p = "-" if k == "standard" else f"{mann_whitney(reeval, std_reeval):.2g}"
        audits = [a for f in fs for a in f.audits]
        if audits or "+" in k:
            a = false_stop_rate(audits, fs[0].direction)
            rate = ("no audit with a best known" if a.rate is None else
                    f"{a.rate:.1%} [{a.low:.1%}, {a.high:.1%}] ({a.false_stops}/{a.n})")
            audit_steps = f"{np.median([f.audit_steps for f in fs]):,.0f}"
        else:
            rate, audit_steps = "-", "-"
        ts = [steps_to(f, target, budget) for f in fs]
        t_med = t_std if k == "standard" else median_with_inf(ts)
        reach = sum(map(math.isfinite, ts))
        if k == "standard":
            savings = "1x (by definition)"
        elif math.isfinite(t_med):
            savings = f"{t_std / t_med:.2f}x"
        else:
            savings = "never (median seed)"
        halted = sum(f.halted for f in fs)
        total = sum(f.bodies for f in fs)
        lines.append(
            f"| {k} | {len(fs)} | {median_iqr(bodies, '.1f')} | {median_iqr(reeval, '.3g')} | {p} | "
            f"{halted}/{total} | {rate} | {audit_steps} | {np.median([f.wall for f in fs]):.0f} | "
            f"{reach}/{len(fs)} | {'never' if not math.isfinite(t_med) else f'{t_med:,.0f}'} | "
            f"{savings} |")
    lines += ["", "Audits (every audited halted body of the arm, seeds pooled): where it was halted "
              "(inner evaluation t), what it had then and what it finished with, learning on to "
              "the end of its inner budget; regret = max(0, finished - best known at the halt).",
              "", "| arm | audits | halted at t (median) | f at halt (median) | finished f (median) "
              "| gain from learning on (median) | false stops: halted at t (median) (count) | "
              "regret mean | "
              "regret max |", "|---|---|---|---|---|---|---|---|---|"]
    for k in keys:
        audits = [a for f in by[k] for a in f.audits]
        if not audits:
            continue
        s = false_stop_rate(audits, by[k][0].direction)
        sign = direction_sign(by[k][0].direction)
        known = [a for a in audits if a["best_known"] is not None and a["fitness"] is not None]
        false_t = sorted(a["halted_at"] for a in known
                         if sign * (a["fitness"] - a["best_known"]) > 0)
        gain = [a["fitness"] - a["halted_fitness"] for a in audits
                if a["fitness"] is not None and a["halted_fitness"] is not None]
        lines.append(
            f"| {k} | {len(audits)} | {_med([a['halted_at'] for a in audits])} | "
            f"{_med([a['halted_fitness'] for a in audits if a['halted_fitness'] is not None])} | "
            f"{_med([a['fitness'] for a in audits if a['fitness'] is not None])} | {_med(gain)} | "
            f"{_med(false_t)} ({len(false_t)}) | "
            f"{'-' if s.regret_mean is None else f'{s.regret_mean:.3g}'} | "
            f"{'-' if s.regret_max is None else f'{s.regret_max:.3g}'} |")
    return "\n".join(lines) + "\n"


def main(argv: Sequence[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true",
                    help=f"seeds 0-{QUICK_SEEDS - 1} of the full grid (all arms, same budgets)")
    ap.add_argument("--world", choices=["2d", "arena", "both"], default="both")
    ap.add_argument("--out", default=str(ROOT / "runs" / "bench_body_stoppers"))
    ap.add_argument("--jobs", type=int, default=1)
    ap.add_argument("--seeds", type=int, default=None, help="seeds 0..N-1 (overrides --quick)")
    ap.add_argument("--arms", nargs="+", default=None, help="run only these arms")
    ap.add_argument("--table-only", action="store_true", help="tabulate the runs in --out, run none")
    args = ap.parse_args(argv)
    n = args.seeds if args.seeds is not None else (QUICK_SEEDS if args.quick else FULL_SEEDS)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    for world in (["2d", "arena"] if args.world == "both" else [args.world]):
        w = WORLDS[world]
        unknown = set(args.arms or ()) - set(arms(w))
        if unknown:
            raise SystemExit(f"--arms: unknown arm(s) {', '.join(sorted(unknown))}; "
                             f"known: {', '.join(arms(w))}")
        runs_dir = out / world
        if not args.table_only:
            path = suite_file(world, w, range(n), args.arms, out)
            t0 = time.perf_counter()
            run_suite(path, runs_dir, jobs=args.jobs, progress=True)
            print(f"{world}: suite finished in {time.perf_counter() - t0:.0f} s "
                  f"(--jobs {args.jobs}; finished runs skipped)")
        try:
            done = [r for r in load_runs([runs_dir]) if r.status == "done"]
        except StoreError as exc:
            raise SystemExit(f"{world}: {exc}") from None
        text = table(world, w, done)
        (out / f"{world}.md").write_text(text)
        print("\n" + text)


if __name__ == "__main__":
    main()
