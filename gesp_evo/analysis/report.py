"""Compare stopping criteria at equal compute: attainment curves, evaluation ratios, p-values.

Runs are grouped into *panels* (every label but the compared one, e.g. one panel per encoding)
and *variants* (the compared label, ``stopper`` by default: one line each). Compute is counted in
simulated steps; every panel is cut at the smallest budget its runs all reached, so no variant is
credited with steps another did not get. Statistics: two-sided Mann-Whitney U (scipy), pointwise
along the curve as in the paper (alpha 0.01, no family-wise correction), and on the final values.
"""

from __future__ import annotations

import math
from collections import defaultdict
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from scipy.stats import mannwhitneyu

from gesp_evo.analysis.runs import RunData, load_runs
from gesp_evo.stopping import STOPPED

ALPHA = 0.01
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


def mann_whitney(a: list[float], b: list[float]) -> float:
    """Two-sided Mann-Whitney p-value; NaN when either sample is too small or all equal."""
    a = [x for x in a if math.isfinite(x)]
    b = [x for x in b if math.isfinite(x)]
    if len(a) < 2 or len(b) < 2:
        return math.nan
    if len(set(a) | set(b)) == 1:
        return 1.0
    return float(mannwhitneyu(a, b, alternative="two-sided").pvalue)


def median_iqr(values: list[float], fmt: str = ".4g") -> str:
    """``median [Q1, Q3]`` of the finite values (``n/a`` when there are none)."""
    v = [x for x in values if math.isfinite(x)]
    if not v:
        return "n/a"
    q1, med, q3 = np.percentile(v, [25, 50, 75])
    return f"{med:{fmt}} [{q1:{fmt}}, {q3:{fmt}}]"


def _p(p: float) -> str:
    return "n/a" if not math.isfinite(p) else (f"{p:.2g}" + (" *" if p < ALPHA else ""))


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
        base = _baseline(v)
        ordered[p] = {base: v[base], **{k: rs for k, rs in v.items() if k != base}}
    return ordered


def _baseline(variants: dict[str, list[RunData]]) -> str:
    for name in ("standard", "never"):
        if name in variants:
            return name
    return next(iter(variants))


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


def summarize_panel(variants: dict[str, list[RunData]]) -> tuple[float, list[VariantSummary]]:
    """The common step budget of a panel and one summary per variant."""
    budget = min(
        min(r.cum_steps[-1] if len(r.cum_steps) else 0 for r in rs) for rs in variants.values()
    )
    for rs in variants.values():
        for r in rs:
            if r.budget_steps:
                budget = min(budget, r.budget_steps)
    base = _baseline(variants)
    base_runs = variants[base]
    base_evals = {r.seed: r.evaluations_within(budget) for r in base_runs}
    base_train = [r.final_best(budget) for r in base_runs]
    base_re = [_reeval_score(r, budget) for r in base_runs]
    out = []
    for name, rs in variants.items():
        evals = [r.evaluations_within(budget) for r in rs]
        n_used = [max(e, 1) for e in evals]
        stopped = sum(int((r.outcome[:n] == STOPPED).sum()) for r, n in zip(rs, n_used,
                                                                               strict=True))
        steps = sum(int(r.steps[:n].sum()) for r, n in zip(rs, n_used, strict=True))
        per_seed = [e / base_evals[r.seed] for r, e in zip(rs, evals, strict=True)
                    if base_evals.get(r.seed)]
        total_base = sum(base_evals.values())
        train = [r.final_best(budget) for r in rs]
        re = [_reeval_score(r, budget) for r in rs]
        out.append(VariantSummary(
            variant=name, runs=len(rs), evaluations=evals,
            stopped_share=stopped / max(sum(n_used), 1), steps_per_eval=steps / max(sum(n_used), 1),
            final_train=train, reeval=re,
            ratio_total=sum(evals) / total_base if total_base else math.nan,
            ratio_per_seed=float(np.median(per_seed)) if per_seed else math.nan,
            p_train=mann_whitney(train, base_train) if name != base else math.nan,
            p_reeval=mann_whitney(re, base_re) if name != base else math.nan,
        ))
    return float(budget), out


def markdown_table(panel: str, budget: float, rows: list[VariantSummary], base: str) -> str:
    lines = [
        f"### {panel}",
        "",
        f"Equal budget: {budget:,.0f} simulated steps per run; baseline `{base}`; "
        f"`*` marks p < {ALPHA} (two-sided Mann-Whitney vs the baseline).",
        "",
        "| variant | runs | evaluations (median) | ratio vs baseline (total / per-seed median) "
        "| steps per evaluation | stopped | best eligible f (median [IQR]) | p | "
        "re-evaluated f (median [IQR]) | p |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        lines.append(
            f"| {r.variant} | {r.runs} | {np.median(r.evaluations):.0f} | "
            f"{r.ratio_total:.2f} / {r.ratio_per_seed:.2f} | {r.steps_per_eval:.0f} | "
            f"{100 * r.stopped_share:.0f} % | {median_iqr(r.final_train)} | {_p(r.p_train)} | "
            f"{median_iqr(r.reeval)} | {_p(r.p_reeval)} |"
        )
    return "\n".join(lines) + "\n"


def _steps_label(x: float, _pos: int) -> str:
    if abs(x) >= 1e6:
        return f"{x / 1e6:g}M"
    return f"{x / 1e3:g}k" if abs(x) >= 1e3 else f"{x:g}"


def _attainment(ax, variants: dict[str, list[RunData]], budget: float, curve: str,
                ylabel: str) -> None:
    """Median and IQR band of ``curve`` ("best_at" or "reeval_best_at") against steps, with
    ticks where a variant differs from the baseline (pointwise p < alpha)."""
    from matplotlib.ticker import FuncFormatter

    grid = np.linspace(0, budget, GRID_POINTS)
    base = _baseline(variants)
    base_m = np.array([getattr(r, curve)(grid) for r in variants[base]])
    for k, (name, rs) in enumerate(variants.items()):
        m = np.array([getattr(r, curve)(grid) for r in rs])
        # a point is drawn once every run of the variant has a value there: a median over the
        # runs that happen to have started would jump down as the others arrive
        med = np.median(m, axis=0)
        q1, q3 = np.percentile(m, [25, 75], axis=0)
        color = f"C{k}"
        ax.plot(grid, med, color=color, label=f"{name} (n={len(rs)})")
        ax.fill_between(grid, q1, q3, color=color, alpha=0.2, linewidth=0)
        if name != base:
            sig = np.array([mann_whitney(list(m[:, j]), list(base_m[:, j])) < ALPHA
                            for j in range(len(grid))])
            if sig.any():
                ax.scatter(grid[sig], np.zeros(sig.sum()), marker="|", color=color,
                           transform=ax.get_xaxis_transform(), s=30, clip_on=False)
    ax.xaxis.set_major_formatter(FuncFormatter(_steps_label))
    ax.set_xlabel("simulated steps")
    ax.set_ylabel(ylabel)
    ax.legend(loc="lower right", fontsize="small")
    ax.grid(alpha=0.3)


def plot_panels(panels: dict[str, dict[str, list[RunData]]], budgets: dict[str, float],
                path: Path) -> None:
    """One column per panel. Top row: best eligible training objective against simulated
    steps. Bottom row (when the runs re-evaluated each generation's best without stopping):
    the best re-evaluated objective, the fair comparison when a stopper changes what the
    training objective means (the wall of death caps it)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    n = len(panels)
    with_reeval = any(r.reeval_generation for v in panels.values() for rs in v.values() for r in rs)
    rows = 2 if with_reeval else 1
    fig, axes = plt.subplots(rows, n, figsize=(5.5 * n, 4.0 * rows), squeeze=False)
    for col, (panel, variants) in enumerate(panels.items()):
        _attainment(axes[0, col], variants, budgets[panel], "best_at", "best eligible objective")
        axes[0, col].set_title(f"{panel}: training")
        if with_reeval:
            _attainment(axes[1, col], variants, budgets[panel], "reeval_best_at",
                        "best re-evaluated objective")
            axes[1, col].set_title(f"{panel}: re-evaluated without stopping")
    fig.suptitle("Attainment: median and IQR over seeds; ticks on the x axis: p < 0.01 vs baseline")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def write_report(paths: list[str | Path], out_dir: str | Path, compare: str = "stopper") -> Path:
    """Read every run under ``paths`` and write ``report.md`` and ``attainment.png`` to
    ``out_dir``; returns the Markdown file's path."""
    runs = load_runs(paths)
    panels = group_runs(runs, compare)
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    budgets: dict[str, float] = {}
    parts = ["# gesp-evo report", "",
             f"{len(runs)} runs from {', '.join(map(str, paths))}.", "",
             "![attainment](attainment.png)", ""]
    for panel, variants in panels.items():
        budget, rows = summarize_panel(variants)
        budgets[panel] = budget
        parts.append(markdown_table(panel, budget, rows, _baseline(variants)))
    plot_panels(panels, budgets, out / "attainment.png")
    parts += _nested_parts(panels, budgets, out)
    md = out / "report.md"
    md.write_text("\n".join(parts))
    return md


def _nested_parts(panels: dict[str, dict[str, list[RunData]]], budgets: dict[str, float],
                  out: Path) -> list[str]:
    """For panels of nested runs: compute per body, a fan of learning curves per variant and
    a GIF of each variant's best body."""
    from gesp_evo.analysis.nested import best_body_gif, is_nested, nested_table, plot_learning_fans

    parts: list[str] = []
    for panel, variants in panels.items():
        if not all(is_nested(r) for rs in variants.values() for r in rs):
            continue
        slug = panel.replace("/", "-").replace(" ", "_")
        parts += ["## Nested runs", "", nested_table(panel, variants, budgets[panel])]
        fan = out / f"learning_curves_{slug}.png"
        plot_learning_fans(variants, fan)
        parts += [f"![learning curves]({fan.name})", ""]
        for label, runs in variants.items():
            gif = best_body_gif(runs, out / f"best_{slug}_{label}.gif")
            if gif is not None:
                parts += [f"Best body, {label}: ![best body]({gif.name})", ""]
    return parts
