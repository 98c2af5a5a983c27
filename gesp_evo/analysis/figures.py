"""The report's figures: attainment curves with significance strips, and box plots of the finals."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np

from gesp_evo.analysis.runs import RunData
from gesp_evo.analysis.stats import ALPHA, pointwise_pvalues
from gesp_evo.analysis.summary import GRID_POINTS, baseline, best_counted, first_generation

#: attainment panels per row of the figure (more panels wrap onto further rows)
PANEL_COLUMNS = 3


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

    base = baseline(variants)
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
