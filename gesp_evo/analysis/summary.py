"""Runs grouped into panels and variants, and each variant's numbers at the panel's equal budget.

Runs are grouped into *panels* (every label but the compared one, e.g. one panel per encoding)
and *variants* (the compared label, ``stopper`` by default: one line each). Compute is counted in
simulated steps; every panel is cut at the smallest budget its runs all reached, so no variant is
credited with steps another did not get.
"""

from __future__ import annotations

import math
import re
from collections import defaultdict
from dataclasses import dataclass, field

import numpy as np

from gesp_evo.analysis.runs import RunData
from gesp_evo.analysis.stats import mann_whitney, median_curve
from gesp_evo.stopping import STOPPED

GRID_POINTS = 200


@dataclass
class VariantSummary:
    variant: str
    runs: int
    evaluations: list[int]
    stopped_share: float
    steps_per_eval: float
    final_train: list[float]
    reeval: list[float]
    ratio_total: float
    ratio_per_seed: float
    p_train: float
    p_reeval: float
    #: simulated steps per evaluation over the baseline's
    steps_ratio: float = math.nan
    #: share of the budget after which this variant's median best reached the baseline's final
    #: median best (NaN: never); 1 - reach is the compute saved for the baseline's result
    reach: float = math.nan
    #: steps simulated beyond the budget's by speculative parallel runs, summed over runs, and
    #: the steps the runs count (their whole length, not cut at the panel's budget)
    speculative_steps: int = 0
    counted_steps: int = 0
    #: per run whose first generation needed more than the budget: (evaluations, steps) of
    #: that generation, which the row counts (the budget is checked between generations)
    overshoot: list[tuple[int, int]] = field(default_factory=list)


def group_runs(runs: list[RunData], compare: str = "stopper") -> dict[str, dict[str, list[RunData]]]:
    """panel -> variant -> runs."""
    panels: dict[str, dict[str, list[RunData]]] = defaultdict(lambda: defaultdict(list))
    for r in runs:
        labels = dict(r.labels)
        variant = labels.pop(compare, None)
        if variant is None:
            variant = r.name
        panel = " / ".join(f"{v}" for v in labels.values()) or "all runs"
        panels[panel][variant].append(r)
    ordered = {}
    for p, v in panels.items():
        base = baseline(v)
        rest = sorted((k for k in v if k != base), key=_natural)
        ordered[p] = {base: v[base], **{k: v[k] for k in rest}}
    return ordered


def _natural(label: str) -> list[tuple[int, float | str]]:
    """Sort key that orders ``t0 < t0.05 < t0.2 < t0.5`` (numbers by value, not as text)."""
    parts = re.split(r"(\d+(?:\.\d+)?)", label)
    return [(0, float(x)) if i % 2 else (1, x) for i, x in enumerate(parts) if x]


def baseline(variants: dict[str, list[RunData]]) -> str:
    for name in ("standard", "never"):
        if name in variants:
            return name
    return next(iter(variants))


def reach_target(base_train: list[float]) -> float:
    """What the ``reach`` column aims at: the baseline's final median best eligible f (NaN
    when no baseline run has one)."""
    return float(np.nanmedian(base_train)) if np.isfinite(base_train).any() else math.nan


def _reeval_score(r: RunData, budget: float) -> float:
    if r.reeval_final:
        return float(np.mean(r.reeval_final))
    if r.reeval_generation:
        last = {}
        for g, c in zip(r.generation, r.cum_steps, strict=True):
            last[int(g)] = int(c)
        vals = [f for g, f in r.reeval_generation if last.get(g, math.inf) <= budget]
        vals = [v for v in vals if math.isfinite(v)]
        if vals:
            return float(max(r.sign * v for v in vals) * r.sign)
    return math.nan


def first_generation(r: RunData) -> tuple[int, int]:
    """(evaluations, simulated steps) of the run's first generation ((0, 0) before any)."""
    if not len(r.cum_steps):
        return 0, 0
    n = int(np.count_nonzero(r.generation == r.generation[0])) if len(r.generation) else 1
    return n, int(r.cum_steps[n - 1])


def counted_evaluations(r: RunData, budget: float) -> int:
    """Evaluations a run spent within ``budget`` steps, and at least its whole first
    generation: the budget is checked between generations, so a first generation that needs
    more than the budget still runs whole, and what ran is counted (the table says so)."""
    return max(r.evaluations_within(budget), first_generation(r)[0])


def best_counted(r: RunData, budget: float) -> float:
    """Best eligible fitness after the run's counted evaluations (NaN before an eligible one)."""
    n = counted_evaluations(r, budget)
    return float(r.best_so_far()[n - 1]) if n else math.nan


def summarize_panel(variants: dict[str, list[RunData]]) -> tuple[float, list[VariantSummary]]:
    """The common step budget of a panel and one summary per variant."""
    budget = min(
        min(r.cum_steps[-1] if len(r.cum_steps) else 0 for r in rs) for rs in variants.values()
    )
    for rs in variants.values():
        for r in rs:
            if r.budget_steps:
                budget = min(budget, r.budget_steps)
    base = baseline(variants)
    base_runs = variants[base]
    base_evals = {r.seed: counted_evaluations(r, budget) for r in base_runs}
    base_train = [best_counted(r, budget) for r in base_runs]
    base_re = [_reeval_score(r, max(budget, first_generation(r)[1])) for r in base_runs]
    grid = np.linspace(0, budget, GRID_POINTS)
    sign = base_runs[0].sign
    target = reach_target(base_train)
    base_used = [max(counted_evaluations(r, budget), 1) for r in base_runs]
    base_spe = (sum(int(r.steps[:n].sum()) for r, n in zip(base_runs, base_used, strict=True))
                / max(sum(base_used), 1))
    out = []
    for name, rs in variants.items():
        evals = [counted_evaluations(r, budget) for r in rs]
        n_used = [max(e, 1) for e in evals]
        stopped = sum(int((r.outcome[:n] == STOPPED).sum()) for r, n in zip(rs, n_used,
                                                                               strict=True))
        steps = sum(int(r.steps[:n].sum()) for r, n in zip(rs, n_used, strict=True))
        per_seed = [e / base_evals[r.seed] for r, e in zip(rs, evals, strict=True)
                    if base_evals.get(r.seed)]
        total_base = sum(base_evals.values())
        train = [best_counted(r, budget) for r in rs]
        re = [_reeval_score(r, max(budget, first_generation(r)[1])) for r in rs]
        med = median_curve([r.best_at(grid) for r in rs])
        hit = np.nonzero(np.isfinite(med) & (sign * med >= sign * target))[0]
        reach = float(grid[hit[0]] / budget) if len(hit) and budget > 0 else math.nan
        spe = steps / max(sum(n_used), 1)
        out.append(VariantSummary(
            variant=name, runs=len(rs), evaluations=evals,
            stopped_share=stopped / max(sum(n_used), 1), steps_per_eval=steps / max(sum(n_used), 1),
            final_train=train, reeval=re,
            ratio_total=sum(evals) / total_base if total_base else math.nan,
            ratio_per_seed=float(np.median(per_seed)) if per_seed else math.nan,
            p_train=mann_whitney(train, base_train) if name != base else math.nan,
            p_reeval=mann_whitney(re, base_re) if name != base else math.nan,
            steps_ratio=spe / base_spe if base_spe else math.nan, reach=reach,
            speculative_steps=sum(r.speculative_steps for r in rs),
            counted_steps=sum(int(r.cum_steps[-1]) if len(r.cum_steps) else 0 for r in rs),
            overshoot=[first_generation(r) for r in rs if first_generation(r)[1] > budget],
        ))
    return float(budget), out
