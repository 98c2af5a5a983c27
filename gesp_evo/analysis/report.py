"""Compare stopping criteria at equal compute: attainment curves, evaluation ratios, p-values.

Runs are grouped into *panels* (every label but the compared one, e.g. one panel per encoding)
and *variants* (the compared label, ``stopper`` by default: one line each). Compute is counted in
simulated steps; every panel is cut at the smallest budget its runs all reached, so no variant is
credited with steps another did not get. Statistics: two-sided Mann-Whitney U (scipy), pointwise
along the curve as in the paper (alpha 0.01, no family-wise correction), and on the final values.

``write_report`` writes ``report.md`` and, from it, ``report.html``: one page with every image
embedded (attainment against simulated steps and against evaluation wall seconds with a
significance strip, box plots of the final values, each arm's best solution, nested panels) and
each arm's config. Everything is rebuilt from the run stores alone.
"""

from __future__ import annotations

import math
import re
from collections import defaultdict
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from scipy.stats import mannwhitneyu

from gesp_evo.analysis.runs import RunData, load_runs
from gesp_evo.stopping import STOPPED

ALPHA = 0.01
GRID_POINTS = 200
#: attainment panels per row of the figure (more panels wrap onto further rows)
PANEL_COLUMNS = 3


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


def pointwise_pvalues(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Two-sided Mann-Whitney p-value at every column of two (runs x points) matrices."""
    if a.shape[1] != b.shape[1]:
        raise ValueError(f"different grids: {a.shape[1]} and {b.shape[1]} points")
    out = np.full(a.shape[1], math.nan)
    if a.shape[0] < 2 or b.shape[0] < 2:
        return out
    # One scipy call per kind of column rather than one per column (an attainment plot has
    # hundreds): scipy picks its exact or asymptotic method once per call, from the sample
    # sizes and whether *any* column has ties, so columns with and without ties go in separate
    # calls and each gets the method ``mann_whitney`` would pick for it alone.
    both = np.vstack([a, b])
    finite = np.isfinite(both).all(axis=0)
    ordered = np.sort(both, axis=0)
    equal_neighbours = ordered[1:] == ordered[:-1]
    constant = equal_neighbours.all(axis=0)
    tied = equal_neighbours.any(axis=0)
    for cols in (finite & ~tied, finite & tied & ~constant):
        if cols.any():
            out[cols] = mannwhitneyu(a[:, cols], b[:, cols], alternative="two-sided",
                                     axis=0).pvalue
    out[finite & constant] = 1.0
    for j in np.flatnonzero(~finite):  # runs without a value at a point drop out there
        out[j] = mann_whitney(list(a[:, j]), list(b[:, j]))
    return out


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
        rest = sorted((k for k in v if k != base), key=_natural)
        ordered[p] = {base: v[base], **{k: v[k] for k in rest}}
    return ordered


def _natural(label: str) -> list[tuple[int, float | str]]:
    """Sort key that orders ``t0 < t0.05 < t0.2 < t0.5`` (numbers by value, not as text)."""
    parts = re.split(r"(\d+(?:\.\d+)?)", label)
    return [(0, float(x)) if i % 2 else (1, x) for i, x in enumerate(parts) if x]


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
    base = _baseline(variants)
    base_runs = variants[base]
    base_evals = {r.seed: counted_evaluations(r, budget) for r in base_runs}
    base_train = [best_counted(r, budget) for r in base_runs]
    base_re = [_reeval_score(r, max(budget, first_generation(r)[1])) for r in base_runs]
    grid = np.linspace(0, budget, GRID_POINTS)
    sign = base_runs[0].sign
    target = float(np.nanmedian(base_train)) if np.isfinite(base_train).any() else math.nan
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
        med = _median_curve([r.best_at(grid) for r in rs])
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


def _median_curve(curves: list[np.ndarray]) -> np.ndarray:
    """Median over runs, defined where every run has a value (NaN elsewhere)."""
    m = np.array(curves, dtype=float)
    out = np.full(m.shape[1], np.nan)
    ok = np.isfinite(m).all(axis=0)
    if ok.any():
        out[ok] = np.median(m[:, ok], axis=0)
    return out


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


def _wrap(text: str, inches: float) -> str:
    """``text`` broken into lines that fit ``inches`` of figure width at 10 pt."""
    import textwrap

    return "\n".join(textwrap.wrap(text, max(int(inches * 11.5), 20)))


def _steps_label(x: float, _pos: int) -> str:
    if abs(x) >= 1e6:
        return f"{x / 1e6:g}M"
    return f"{x / 1e3:g}k" if abs(x) >= 1e3 else f"{x:g}"


def _curve_matrix(rs: list[RunData], grid: np.ndarray, kind: str) -> np.ndarray:
    fn = {"steps": RunData.best_at, "wall": RunData.best_at_wall,
          "reeval": RunData.reeval_best_at}[kind]
    return np.array([fn(r, grid) for r in rs], dtype=float)


def _attainment(ax, strip, variants: dict[str, list[RunData]], grid: np.ndarray, kind: str,
                xlabel: str, ylabel: str) -> None:
    """Median and IQR band of each variant's attainment on ``grid`` (a point is drawn once
    every run of the variant has a value there: a median over the runs that happen to have
    started would jump down as the others arrive), and below it a strip with one row per
    variant, filled where it differs from the baseline (pointwise p < alpha)."""
    from matplotlib.ticker import FuncFormatter

    base = _baseline(variants)
    base_m = _curve_matrix(variants[base], grid, kind)
    others = [n for n in variants if n != base]
    right = float(grid[-1])  # widened to show a first generation beyond the budget
    for k, (name, rs) in enumerate(variants.items()):
        m = _curve_matrix(rs, grid, kind)
        ok = np.isfinite(m).all(axis=0)
        med = np.full(len(grid), np.nan)
        q1, q3 = med.copy(), med.copy()
        if ok.any():
            med[ok] = np.median(m[:, ok], axis=0)
            q1[ok], q3[ok] = np.percentile(m[:, ok], [25, 75], axis=0)
        color = f"C{k}"
        if kind == "steps" and not ok.any():  # every run's first generation overshot
            firsts = [first_generation(r) for r in rs]
            x = float(np.median([steps for _, steps in firsts]))
            y = float(np.nanmedian([best_counted(r, 0) for r in rs]))
            ax.plot([x], [y], "o", color=color, label=f"{name} (n={len(rs)}): first generation, "
                    f"{x:,.0f} steps, over the budget")
            right = max(right, x * 1.04)
            continue
        ax.plot(grid, med, color=color, label=f"{name} (n={len(rs)})")
        ax.fill_between(grid, q1, q3, color=color, alpha=0.2, linewidth=0)
        if name != base:
            row = others.index(name)
            sig = pointwise_pvalues(m, base_m) < ALPHA
            strip.fill_between(grid, row + 0.1, row + 0.9, where=sig, color=color, step="mid",
                               linewidth=0)
    fmt = FuncFormatter(_steps_label) if kind != "wall" else FuncFormatter(lambda x, _p: f"{x:g}")
    for a in (ax, strip):
        a.xaxis.set_major_formatter(fmt)
        a.set_xlim(grid[0], right)
    ax.tick_params(labelbottom=False)
    ax.set_ylabel(ylabel)
    ax.legend(loc="lower right", fontsize="small")
    ax.grid(alpha=0.3)
    strip.set_ylim(0, max(len(others), 1))
    strip.set_yticks([i + 0.5 for i in range(len(others))])
    strip.set_yticklabels(others, fontsize="x-small")
    strip.invert_yaxis()
    strip.set_xlabel(xlabel)
    strip.grid(axis="x", alpha=0.3)


def plot_panels(panels: dict[str, dict[str, list[RunData]]], budgets: dict[str, float],
                path: Path) -> None:
    """Write :func:`attainment_figure` to ``path``."""
    attainment_figure(panels, budgets).savefig(path, dpi=100)


def attainment_figure(panels: dict[str, dict[str, list[RunData]]],
                      budgets: dict[str, float]) -> Any:
    """One block per panel (at most PANEL_COLUMNS side by side, then further rows). Rows of a
    block: best eligible training objective against simulated steps;
    the same against evaluation wall seconds (what the compute cost in time on this machine);
    and, when the runs re-evaluated each generation's best without stopping, the best
    re-evaluated objective against steps (the fair comparison when a stopper changes what the
    training objective means: the wall of death caps it). Under each plot a significance strip:
    where a variant differs from the baseline, pointwise two-sided Mann-Whitney p < 0.01."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    n = len(panels)
    with_reeval = any(r.reeval_generation for v in panels.values() for rs in v.values() for r in rs)
    kinds = [("steps", "simulated steps", "best eligible objective", "training"),
             ("wall", "evaluation wall seconds (summed)", "best eligible objective",
              "training, against time")]
    if with_reeval:
        kinds.append(("reeval", "simulated steps", "best re-evaluated objective",
                      "re-evaluated without stopping"))
    strip_h = 0.3 + 0.22 * max(max(len(v) for v in panels.values()) - 1, 1)
    block_h = 3.6 + strip_h
    cols = min(n, PANEL_COLUMNS)  # any number of panels: rows of at most PANEL_COLUMNS
    rows = math.ceil(n / cols) * len(kinds)
    width = max(5.8 * cols, 8.0)  # one panel still leaves its titles room
    title = _wrap("Attainment: median and IQR over seeds; strips: p < 0.01 vs the baseline "
                  "(two-sided Mann-Whitney, pointwise)", width)
    top_in = 0.45 + 0.18 * title.count("\n")
    height = block_h * rows + 0.9 * rows + top_in + 0.3
    fig = Figure(figsize=(width, height))
    FigureCanvasAgg(fig)
    outer = fig.add_gridspec(rows, cols, hspace=0.9 / block_h * 1.6, wspace=0.28,
                             top=1 - (top_in + 0.3) / height, bottom=0.55 / height,
                             left=min(1.2 / width, 0.2), right=0.98)  # room for y labels
    for i, (panel, variants) in enumerate(panels.items()):
        col, first_row = i % cols, (i // cols) * len(kinds)
        budget = budgets[panel]
        wall_end = min(float(r.cum_wall[-1]) if len(r.cum_wall) else 0.0
                       for rs in variants.values() for r in rs)
        for k, (kind, xlabel, ylabel, what) in enumerate(kinds):
            inner = outer[first_row + k, col].subgridspec(2, 1, height_ratios=[3.6, strip_h],
                                                          hspace=0.06)
            ax = fig.add_subplot(inner[0])
            strip = fig.add_subplot(inner[1], sharex=ax)
            end = wall_end if kind == "wall" else budget
            grid = np.linspace(0, max(end, 1e-9), GRID_POINTS)
            _attainment(ax, strip, variants, grid, kind, xlabel, ylabel)
            ax.set_title(_wrap(f"{panel}: {what}", width / cols), fontsize=10)
    fig.suptitle(title, fontsize=10, y=1 - 0.2 / height, va="top")
    return fig


def plot_boxes(panels: dict[str, dict[str, list[RunData]]], budgets: dict[str, float],
               path: Path) -> None:
    """Box plots of the final best eligible value per variant, one axis per panel (the
    paper's t_grace figure when the compared label is t_grace): every seed shown as a dot, the
    mean as a red dashed line."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    n = len(panels)
    fig = Figure(figsize=(max(4.2, 0.9 * max(len(v) for v in panels.values()) + 1.5) * n, 3.8))
    FigureCanvasAgg(fig)
    for col, (panel, variants) in enumerate(panels.items()):
        ax = fig.add_subplot(1, n, col + 1)
        names = list(variants)
        data = [[v for v in (best_counted(r, budgets[panel]) for r in variants[k])
                 if np.isfinite(v)] for k in names]
        ax.boxplot([d if d else [np.nan] for d in data], showmeans=True, meanline=True,
                   meanprops={"color": "red", "linestyle": "--"},
                   medianprops={"color": "black"})
        rng = np.random.Generator(np.random.PCG64(0))  # jitter only; fixed for identical files
        for k, d in enumerate(data):
            ax.scatter(k + 1 + rng.uniform(-0.12, 0.12, len(d)), d, s=10, color=f"C{k}",
                       zorder=3)
        ax.set_xticks(range(1, len(names) + 1))
        ax.set_xticklabels(names, rotation=20, fontsize="small")
        ax.set_title(f"{panel}\nat {budgets[panel]:,.0f} steps", fontsize=9)
        ax.set_ylabel("final best eligible objective")
        ax.grid(axis="y", alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=100)


def _slug(text: str) -> str:
    return "".join(c if c.isalnum() or c in "-_." else "_" for c in text).strip("_") or "all"


def _config_parts(panels: dict[str, dict[str, list[RunData]]]) -> list[str]:
    """Each arm's config (its first seed's, as written; seed and name are per run)."""
    import yaml

    parts = ["## Configs", ""]
    for panel, variants in panels.items():
        for name, rs in variants.items():
            r = min(rs, key=lambda x: x.seed)
            cfg = {k: v for k, v in r.config.items() if k not in ("seed", "name")}
            seeds = ", ".join(str(x.seed) for x in sorted(rs, key=lambda x: x.seed))
            parts += [f"``` {panel} / {name} (seeds {seeds})",
                      yaml.safe_dump(cfg, sort_keys=False).rstrip(), "```", ""]
    return parts


def _arm_parts(panels: dict[str, dict[str, list[RunData]]], out: Path,
               gif_frames: int, jobs: int = 1) -> list[str]:
    """The best solution of each arm of the flat panels (nested panels draw theirs).

    Each picture replays a run's best (a 2D GIF simulates and draws hundreds of frames), and
    the pictures are independent, so with ``jobs`` > 1 they are drawn in that many processes.
    """
    from gesp_evo.analysis.arms import best_picture
    from gesp_evo.analysis.nested import is_nested

    wanted: list[tuple[str, str, list[RunData], Path]] = []
    for panel, variants in panels.items():
        if all(is_nested(r) for rs in variants.values() for r in rs):
            continue
        for name, rs in variants.items():
            wanted.append((panel, name, rs, out / f"best_{_slug(panel)}__{_slug(name)}"))
    if jobs > 1 and len(wanted) > 1:
        from concurrent.futures import ProcessPoolExecutor

        with ProcessPoolExecutor(min(jobs, len(wanted))) as pool:
            pics = list(pool.map(best_picture, [w[2] for w in wanted], [w[3] for w in wanted],
                                 [gif_frames] * len(wanted)))
    else:
        pics = [best_picture(rs, stem, frames=gif_frames) for _, _, rs, stem in wanted]
    cells: dict[str, list[str]] = {}
    for (panel, name, _, _), pic in zip(wanted, pics, strict=True):
        if pic is not None:
            cells.setdefault(panel, []).append(f"{name}: ![best of {name}]({pic.name})")
    parts: list[str] = []
    for panel, lines in cells.items():
        parts += [f"### {panel}: the best solution of each arm (no stopping)", ""]
        for c in lines:
            parts += [c, ""]
    if parts:
        parts = ["## Best solutions", ""] + parts
    return parts


def write_report(paths: list[str | Path], out_dir: str | Path, compare: str = "stopper", *,
                 gif_frames: int = 600, html: bool = True, jobs: int = 1) -> Path:
    """Read every run under ``paths`` and write ``report.md`` (and ``report.html`` with every
    image embedded), ``attainment.png``, ``final_boxplots.png`` and the arms' pictures to
    ``out_dir``; returns the Markdown file's path. ``gif_frames``: simulated frames of each
    2D creature's GIF; ``jobs``: processes that draw the arms' pictures."""
    runs = load_runs(paths)
    panels = group_runs(runs, compare)
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    budgets: dict[str, float] = {}
    tables = []
    for panel, variants in panels.items():
        budget, rows = summarize_panel(variants)
        budgets[panel] = budget
        tables.append(markdown_table(panel, budget, rows, _baseline(variants)))
    plot_panels(panels, budgets, out / "attainment.png")
    plot_boxes(panels, budgets, out / "final_boxplots.png")
    parts = ["# gesp-evo report", "",
             f"{len(runs)} runs from {', '.join(map(str, paths))}, compared by `{compare}`.", "",
             "## Attainment", "",
             "![attainment](attainment.png)", "",
             "## Results at equal compute", "", *tables,
             "## Final best per variant", "", "![final best](final_boxplots.png)", ""]
    parts += _arm_parts(panels, out, gif_frames, jobs)
    parts += _nested_parts(panels, budgets, out, gif_frames)
    parts += _config_parts(panels)
    md = out / "report.md"
    md.write_text("\n".join(parts))
    if html:
        from gesp_evo.analysis.html import write_html

        write_html(md)
    return md


def _nested_parts(panels: dict[str, dict[str, list[RunData]]], budgets: dict[str, float],
                  out: Path, gif_frames: int = 600) -> list[str]:
    """For the nested arms of each panel (all of whose runs are nested): the body-stopper
    panel, a fan of learning curves per arm and a GIF of each arm's best body."""
    from gesp_evo.analysis.nested import best_body_gif, is_nested, nested_table, plot_learning_fans

    parts: list[str] = []
    for panel, variants in panels.items():
        nested = {k: rs for k, rs in variants.items() if all(is_nested(r) for r in rs)}
        if not nested:
            continue
        slug = panel.replace("/", "-").replace(" ", "_")
        parts += [nested_table(panel, nested, budgets[panel])]
        fan = out / f"learning_curves_{slug}.png"
        plot_learning_fans(nested, fan)
        parts += [f"![learning curves]({fan.name})", ""]
        for label, runs in nested.items():
            gif = best_body_gif(runs, out / f"best_{slug}_{label}.gif", frames=gif_frames)
            if gif is not None:
                parts += [f"Best body, {label}: ![best body]({gif.name})", ""]
    return ["## Nested runs", "", *parts] if parts else []
