"""The nested runs' part of the report: compute per body, learning-curve fans, retraining, GIFs.

A nested run stores one row per body in ``evaluations`` (its steps are all of its inner
evaluations), so the ordinary attainment plot already shows best body fitness against total
simulated steps. What is particular to nested runs is read from the ``bodies``,
``inner_evaluations`` and ``retrain`` tables, here, from the store alone.
"""

from __future__ import annotations

import logging
from pathlib import Path
from typing import Any

import numpy as np

from gesp_evo.analysis.runs import RunData
from gesp_evo.experiment.store import Store
from gesp_evo.stopping import STOPPED

log = logging.getLogger(__name__)


def _store_facts(r: RunData, budget: float) -> dict[str, Any]:
    """What a run's counted bodies did (those within the budget, and at least its first
    generation, as the report's table counts them); ``frames``: the steps they took, at least
    the budget."""
    from gesp_evo.analysis.report import counted_evaluations

    n = counted_evaluations(r, budget)
    s = Store.open(r.path)
    try:
        bodies = s.bodies()[:n]
        inner = s.inner_evaluations()
        retrain = s.retrain()
    finally:
        s.close()
    ids = {b["evaluation_id"] for b in bodies}
    mine = np.isin(inner["body_id"], list(ids)) if ids else np.zeros(0, dtype=bool)
    return {
        "frames": max(budget, float(bodies[-1]["cum_steps"]) if bodies else 0.0),
        "bodies": len(bodies),
        "inner": int(sum(b["inner_evaluations"] for b in bodies)),
        "bodies_stopped": sum(b["outcome"] == STOPPED for b in bodies),
        "inner_stopped": int((inner["outcome"][mine] == STOPPED).sum()) if ids else 0,
        "retrain": retrain,
    }


def is_nested(r: RunData) -> bool:
    s = Store.open(r.path)
    try:
        return bool(s.meta().get("nested"))
    finally:
        s.close()


def nested_table(panel: str, variants: dict[str, list[RunData]], budget: float) -> str:
    """Bodies and inner evaluations per million simulated frames, and what was stopped."""
    lines = [f"### {panel}: nested runs at {budget:,.0f} frames", "",
             "| variant | runs | bodies / M frames | inner evaluations / M frames | bodies stopped "
             "(outer) | inner evaluations stopped | retrained: phase 1 -> phase 2 (best body) |",
             "|---|---|---|---|---|---|---|"]
    for label, runs in variants.items():
        facts = [_store_facts(r, budget) for r in runs]
        bodies = [f["bodies"] * 1e6 / f["frames"] if f["frames"] > 0 else 0.0 for f in facts]
        inner = [f["inner"] * 1e6 / f["frames"] if f["frames"] > 0 else 0.0 for f in facts]
        b_stop = sum(f["bodies_stopped"] for f in facts) / max(sum(f["bodies"] for f in facts), 1)
        i_stop = sum(f["inner_stopped"] for f in facts) / max(sum(f["inner"] for f in facts), 1)
        phases = [(f["retrain"][0]["first_fitness"], f["retrain"][0]["fitness"])
                  for f in facts if f["retrain"]]
        retrain = (f"{np.median([a for a, _ in phases]):.3g} -> {np.median([b for _, b in phases]):.3g}"
                   if phases else "-")
        lines.append(f"| {label} | {len(runs)} | {np.median(bodies):.2f} | {np.median(inner):.0f} | "
                     f"{100 * b_stop:.0f} % | {100 * i_stop:.0f} % | {retrain} |")
    return "\n".join(lines) + "\n"


def plot_learning_fans(variants: dict[str, list[RunData]], path: Path) -> None:
    """The learning curves of every body of one run per variant (its first seed): best eligible
    inner fitness against inner evaluation, grey for bodies that learned to the end, red for
    bodies whose learning the outer stopper halted."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    n = len(variants)
    fig, axes = plt.subplots(1, n, figsize=(5.0 * n, 3.8), squeeze=False)
    for ax, (label, runs) in zip(axes[0], variants.items(), strict=True):
        run = min(runs, key=lambda r: r.seed)
        s = Store.open(run.path)
        try:
            bodies = s.bodies()
        finally:
            s.close()
        for b in bodies:
            c = b["learning_curve"]
            if c is None or not len(c):
                continue
            c = np.where(np.isfinite(c), c, np.nan)
            stopped = b["outcome"] == STOPPED
            ax.plot(np.arange(1, len(c) + 1), c, color="tab:red" if stopped else "0.45",
                    alpha=0.5 if stopped else 0.35, lw=0.9)
        ax.set_title(f"{label} (seed {run.seed}): {len(bodies)} bodies")
        ax.set_xlabel("inner evaluation")
        ax.set_ylabel("best eligible inner fitness")
    fig.suptitle("Learning curves, one run per variant (red: halted by the outer stopper)", fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _task_of(path: Path) -> dict:
    from gesp_evo.experiment.store import Store

    store = Store.open(path)
    try:
        return dict(store.meta().get("config", {}).get("task", {}))
    finally:
        store.close()


def best_body_gif(runs: list[RunData], path: Path, frames: int = 600) -> Path | None:
    """A GIF of the best body (with its learned controller) of the arm's best run; for arena
    bodies a PNG of the body beside the arena with its visited cells instead."""
    from gesp_evo.experiment.replay import replay

    def best(r: RunData) -> float:
        ok = r.eligible & np.isfinite(r.fitness)
        return float(r.sign * r.fitness[ok].max()) if ok.any() else -np.inf

    candidates = [r for r in runs if np.isfinite(best(r))]
    if not candidates:
        return None
    top = max(candidates, key=best)
    try:
        task = _task_of(top.path)
        if task.get("type") == "arena":  # a wheeled body: a picture with its coverage grid
            from gesp_evo.experiment.replay import show_body

            return show_body(task["arena"], top.path, path.with_suffix(".png"))
        return replay(top.path, path, frames=frames)[0]
    except Exception as exc:  # a report without a GIF beats no report
        log.warning("no GIF for %s: %s", top.path, exc)
        return None
