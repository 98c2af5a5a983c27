"""The report's Markdown table of a panel: one row per variant at the panel's equal budget, and
the sentences that say what its seeds can and cannot show."""

from __future__ import annotations

import math

import numpy as np

from gesp_evo.analysis.stats import ALPHA, median_iqr, seeds_for, smallest_p
from gesp_evo.analysis.summary import VariantSummary, reach_target

#: the level a reader asks of a p when the table's own (``ALPHA``) is out of reach
USUAL_ALPHA = 0.05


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
    lines += seeds_note(rows, base)
    lines += never_note(rows, base, budget)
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


def _count(n: int, word: str) -> str:
    return f"{n} {word}" + ("" if n == 1 else "s")


def seeds_note(rows: list[VariantSummary], base: str) -> list[str]:
    """A paragraph (as Markdown lines) for each pair of seed counts whose exact two-sided
    Mann-Whitney test cannot reach p < ``ALPHA``, saying so and how many seeds can; none when
    every pair can. With 2 seeds per arm no p is below 1/3, so a p of 1 is no evidence that
    the arms are alike."""
    counts = {r.variant: r.runs for r in rows}
    pairs: dict[tuple[int, int], list[str]] = {}
    for r in rows:
        if r.variant != base:
            pairs.setdefault((r.runs, counts[base]), []).append(r.variant)
    out: list[str] = []
    for (n, m), names in pairs.items():
        p = smallest_p(n, m)
        if p < ALPHA:
            continue
        if n == m:
            lead, them = f"{_count(n, 'seed')} per arm", "these arms"
        else:
            arms = ", ".join(f"`{v}`" for v in names)
            lead = f"{_count(n, 'seed')} of {arms} against {m} of `{base}`"
            them = "them"
        allow = f"the smallest p they allow is {p:.2g} (exact two-sided Mann-Whitney)"
        if p >= USUAL_ALPHA:
            text = (f"{lead} cannot tell {them} apart: {allow}, so a p here says nothing "
                    f"either way. Run {seeds_for(USUAL_ALPHA)} seeds per arm for "
                    f"p < {USUAL_ALPHA:g} ({seeds_for(ALPHA)} for `*`, p < {ALPHA:g}).")
        else:
            text = (f"{lead} cannot give `*` (p < {ALPHA:g}): {allow}. Run "
                    f"{seeds_for(ALPHA)} seeds per arm for it.")
        out += ["", text]
    return out


def never_note(rows: list[VariantSummary], base: str, budget: float) -> list[str]:
    """For each arm whose ``reach`` is "never", what that says at this budget: its median best
    does not get to the baseline's final median within the whole budget, and where its runs end
    (up to 5 runs; more are in the table's median [IQR])."""
    target = reach_target(next(r.final_train for r in rows if r.variant == base))
    out: list[str] = []
    for r in rows:
        if r.variant == base or math.isfinite(r.reach) or r.overshoot or not math.isfinite(target):
            continue
        ends = sorted(v for v in r.final_train if math.isfinite(v))
        where = ""
        if 0 < len(ends) <= 5:
            listed = [f"{v:.4g}" for v in ends]
            joined = listed[0] if len(listed) == 1 else ", ".join(listed[:-1]) + " and " + listed[-1]
            where = f" (its {'run ends' if len(ends) == 1 else 'runs end'} at {joined})"
        out += ["", f"`{r.variant}` never: the median best eligible f of its "
                f"{_count(r.runs, 'run')} does not reach {target:.4g}, `{base}`'s final median, "
                f"within all {budget:,.0f} steps of this budget{where}."]
    return out


def _median_int(values: list[int]) -> str:
    return f"{float(np.median(values)):,.0f}"
