"""The report's Markdown table of a panel: one row per variant at the panel's equal budget."""

from __future__ import annotations

import math

import numpy as np

from gesp_evo.analysis.stats import ALPHA, median_iqr
from gesp_evo.analysis.summary import VariantSummary


def _p(p: float) -> str:
    return "n/a" if not math.isfinite(p) else (f"{p:.2g}" + (" *" if p < ALPHA else ""))


def markdown_table(panel: str, budget: float, rows: list[VariantSummary], base: str) -> str:
    lines = [
        f"### {panel}",
        "",
        f"Equal budget: {budget:,.0f} simulated steps per run; baseline `{base}`; "
        f"`*` marks p < {ALPHA} (two-sided Mann-Whitney vs the baseline).",
        "",
        "| variant | runs | evaluations (median) | ratio vs baseline (total / per-seed median) "
        "| steps per evaluation (vs baseline) | stopped | budget share to reach the baseline's "
        "final median (compute saved) | best eligible f (median [IQR]) | p | "
        "re-evaluated f (median [IQR]) | p |",
        "|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        reach = ("n/a (over budget)" if r.overshoot and not math.isfinite(r.reach)
                 else "never" if not math.isfinite(r.reach)
                 else f"{r.reach:.2f} ({100 * (1 - r.reach):.0f} % saved)")
        mark = " (over budget)" if r.overshoot else ""
        lines.append(
            f"| {r.variant}{mark} | {r.runs} | {np.median(r.evaluations):.0f} | "
            f"{r.ratio_total:.2f} / {r.ratio_per_seed:.2f} | {r.steps_per_eval:.0f} "
            f"({r.steps_ratio:.2f}) | {100 * r.stopped_share:.0f} % | {reach} | "
            f"{median_iqr(r.final_train)} | {_p(r.p_train)} | "
            f"{median_iqr(r.reeval)} | {_p(r.p_reeval)} |"
        )
    over = [r for r in rows if r.overshoot]
    if over:
        lines += ["", f"Over the budget: the budget is checked between generations, so a run "
                  f"whose first generation needs more than {budget:,.0f} steps ends after it, "
                  "and its row counts that generation: " + "; ".join(
                      f"`{r.variant}`, {len(r.overshoot)} of {r.runs} runs "
                      f"({_median_int([n for n, _ in r.overshoot])} evaluations in "
                      f"{_median_int([s for _, s in r.overshoot])} steps, median)"
                      for r in over) + "."]
    spec = [r for r in rows if r.speculative_steps]
    if spec:
        lines += ["", "Speculative parallel runs simulated more than their budget counts (cut "
                  "tails and re-runs; the stores equal sequential runs'): " + "; ".join(
                      f"`{r.variant}` {r.speculative_steps:,} steps beyond {r.counted_steps:,} "
                      f"({100 * r.speculative_steps / max(r.counted_steps, 1):.1f} %)"
                      for r in spec) + "."]
    return "\n".join(lines) + "\n"


def _median_int(values: list[int]) -> str:
    return f"{float(np.median(values)):,.0f}"
