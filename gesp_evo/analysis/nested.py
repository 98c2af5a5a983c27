"""The nested runs' part of the report: the body-stopper panel, learning-curve fans, GIFs.

A nested run stores one row per body in ``evaluations`` (its steps are all of its inner
evaluations), so the ordinary attainment plot already shows best body fitness against total
simulated steps. What is particular to nested runs is read from the ``bodies``,
``inner_evaluations``, ``audits`` and ``retrain`` tables, here, from the store alone.

The body-stopper panel (docs/nested.md, "In the report") compares the arms of a panel at the
panel's common step budget: bodies and inner evaluations per million simulated steps (what a
body stopper buys, so arms without one show them too), the share of bodies it halted, the
false-stop rate of its audit with the 95 % Wilson interval (``gesp_evo.analysis.audit``), the
audits' own steps (never in the budget, so shown beside it), and the best body's re-evaluated
fitness. The fan draws every body's learning curve with each halt marked.
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from gesp_evo.analysis.arms import PICTURE_FRAMES, Picture, best_run, task_picture, walk_gif
from gesp_evo.analysis.audit import AuditSummary, false_stop_rate
from gesp_evo.analysis.runs import RunData
from gesp_evo.analysis.stats import median_iqr
from gesp_evo.analysis.summary import counted_evaluations
from gesp_evo.experiment.store import Audit, InnerAudit, Retrained, Store
from gesp_evo.stopping import STOPPED

log = logging.getLogger(__name__)


def is_nested(r: RunData) -> bool:
    with Store.open(r.path) as s:
        return s.run_meta().nested


def body_stopper_text(config: dict[str, Any]) -> str:
    """A run's ``nested.body_stopper`` as one line of YAML flow text in backticks (``none``)."""
    import yaml

    bs = (config.get("nested") or {}).get("body_stopper")
    if not bs:
        return "none"
    text = str(yaml.safe_dump(bs, default_flow_style=True, sort_keys=False, width=10**6))
    return f"`{text.strip()}`"


@dataclass(frozen=True)
class RunBodies:
    """What one nested run's counted bodies did (see :func:`run_bodies`)."""

    #: the steps the counted bodies took, at least the budget (the per-M denominators)
    frames: float
    #: the counted bodies' simulated steps (cum_steps of the last one)
    steps: int
    bodies: int
    inner: int
    halted: int
    inner_stopped: int
    #: the audits of counted bodies, and the inner audits of their inner runs
    audits: list[Audit]
    inner_audits: list[InnerAudit]
    retrain: list[Retrained]
    #: the mean of the run's final re-evaluations of its best body (NaN: none)
    best_reevaluated: float


def run_bodies(r: RunData, budget: float) -> RunBodies:
    """A run's counted bodies (those within the budget, and at least its first generation, as
    the report's tables count them) and what they did, from the store alone."""
    n = counted_evaluations(r, budget)
    with Store.open(r.path) as s:
        bodies = s.bodies()[:n]
        inner = s.inner_evaluations()
        retrain = s.retrain()
        audits, inner_audits = s.audits(), s.inner_audits()
    ids = {b.evaluation_id for b in bodies}
    keys = {(b.generation, b.idx) for b in bodies}
    mine = np.isin(inner.body_id, list(ids)) if ids else np.zeros(0, dtype=bool)
    steps = int(bodies[-1].cum_steps) if bodies else 0
    return RunBodies(
        frames=max(budget, float(steps)), steps=steps, bodies=len(bodies),
        inner=int(sum(b.inner_evaluations for b in bodies)),
        halted=sum(b.outcome == STOPPED for b in bodies),
        inner_stopped=int((inner.outcome[mine] == STOPPED).sum()) if ids else 0,
        audits=[a for a in audits if (a.generation, a.idx) in keys],
        inner_audits=[a for a in inner_audits if (a.generation, a.idx) in keys], retrain=retrain,
        best_reevaluated=float(np.mean(r.reeval_final)) if r.reeval_final else math.nan,
    )


@dataclass(frozen=True)
class ArmBodies:
    """The body-stopper panel's numbers for one arm: per-M-steps rates are medians over the
    arm's runs, shares and the audit are pooled over its runs' counted bodies."""

    label: str
    runs: int
    body_stopper: str
    bodies_per_m: float
    inner_per_m: float
    bodies: int
    halted: int
    inner: int
    inner_stopped: int
    #: the pooled audits' false-stop rate (None: the arm's runs audited no counted body)
    audit: AuditSummary | None
    audits: int
    audit_steps: int
    #: the inner audit (``nested.inner_audit``): configured, its pooled rate (None: no
    #: audit), the audits and their steps
    inner_audited: bool
    inner_audit: AuditSummary | None
    inner_audits: int
    inner_audit_steps: int
    steps: int
    best_reevaluated: list[float]
    retrain: tuple[float, float] | None

    @property
    def halted_share(self) -> float:
        return self.halted / max(self.bodies, 1)

    @property
    def inner_stopped_share(self) -> float:
        return self.inner_stopped / max(self.inner, 1)


def arm_bodies(label: str, runs: list[RunData], budget: float) -> ArmBodies:
    """One arm's row of the body-stopper panel at ``budget`` steps."""
    facts = [run_bodies(r, budget) for r in runs]
    first = min(runs, key=lambda r: r.seed)
    audits = [a for f in facts for a in f.audits]
    inner = [a for f in facts for a in f.inner_audits]
    phases = [(f.retrain[0].first_fitness, f.retrain[0].fitness) for f in facts if f.retrain]
    return ArmBodies(
        label=label, runs=len(runs), body_stopper=body_stopper_text(first.config),
        bodies_per_m=float(np.median([f.bodies * 1e6 / f.frames if f.frames > 0 else 0.0
                                      for f in facts])),
        inner_per_m=float(np.median([f.inner * 1e6 / f.frames if f.frames > 0 else 0.0
                                     for f in facts])),
        bodies=sum(f.bodies for f in facts), halted=sum(f.halted for f in facts),
        inner=sum(f.inner for f in facts), inner_stopped=sum(f.inner_stopped for f in facts),
        audit=false_stop_rate(audits, first.direction) if audits else None,
        audits=len(audits), audit_steps=int(sum(a.steps for a in audits)),
        inner_audited=(first.config.get("nested") or {}).get("inner_audit") is not None,
        inner_audit=false_stop_rate(inner, first.direction, level="inner") if inner else None,
        inner_audits=len(inner), inner_audit_steps=int(sum(a.steps for a in inner)),
        steps=sum(f.steps for f in facts),
        best_reevaluated=[f.best_reevaluated for f in facts],
        retrain=((float(np.median([a for a, _ in phases])), float(np.median([b for _, b in phases])))
                 if phases else None),
    )


def false_stop_cell(audit: AuditSummary | None) -> str:
    """The false-stop rate with its 95 % Wilson interval and the regret, for a table cell."""
    if audit is None:
        return "no audits"
    if audit.rate is None:
        return ("n/a (no best inner fitness known at the audited stops)" if audit.level == "inner"
                else "n/a (no best body known at the audited halts)")
    return (f"{audit.false_stops}/{audit.n} = {audit.rate:.3g} [{audit.low:.3g}, "
            f"{audit.high:.3g}], regret mean {audit.regret_mean:.3g}")


def audit_steps_cell(a: ArmBodies) -> str:
    """The audits' steps, which the budget never counts, beside the counted steps (the inner
    audits' apart, when the arm has them)."""
    if not a.audits and not a.inner_audits:
        return "-"
    return "; ".join(
        f"{n:,} in {k} {what}audits ({100 * n / max(a.steps, 1):.1f} % on top of {a.steps:,})"
        for n, k, what in ((a.audit_steps, a.audits, ""),
                           (a.inner_audit_steps, a.inner_audits, "inner ")) if k)


def nested_table(panel: str, variants: dict[str, list[RunData]], budget: float) -> str:
    """The body-stopper panel: compute per body (bodies and inner evaluations per million
    simulated steps), what the body stopper halted, the false-stop audit, the best body's
    re-evaluated fitness and the retraining, one row per arm."""
    arms = [arm_bodies(label, runs, budget) for label, runs in variants.items()]
    inner = any(a.inner_audited for a in arms)  # the inner audit's column, when an arm has it
    lines = [f"### {panel}: nested runs at {budget:,.0f} simulated steps", "",
             "| arm | runs | body stopper | bodies / M steps | inner evaluations / M steps | "
             "bodies halted by the body stopper | inner evaluations stopped | false-stop rate "
             "(95 % Wilson interval) | "
             + ("inner false-stop rate (95 % Wilson interval) | " if inner else "")
             + "audit steps (outside the budget) | best body re-evaluated "
             "f (median [IQR]) | retrained: phase 1 -> phase 2 (best body) |",
             "|---|---|---|---|---|---|---|---|---|---|---|" + ("---|" if inner else "")]
    for a in arms:
        retrain = "-" if a.retrain is None else f"{a.retrain[0]:.3g} -> {a.retrain[1]:.3g}"
        inner_cell = f"{false_stop_cell(a.inner_audit)} | " if inner else ""
        lines.append(
            f"| {a.label} | {a.runs} | {a.body_stopper} | {a.bodies_per_m:.2f} | "
            f"{a.inner_per_m:.0f} | {a.halted}/{a.bodies} ({100 * a.halted_share:.0f} %) | "
            f"{100 * a.inner_stopped_share:.0f} % | {false_stop_cell(a.audit)} | {inner_cell}"
            f"{audit_steps_cell(a)} | {median_iqr(a.best_reevaluated)} | {retrain} |")
    return "\n".join(lines) + "\n"


def plot_learning_fans(variants: dict[str, list[RunData]], path: Path) -> None:
    """The learning curves of every body of one run per arm (its first seed): best eligible
    inner fitness against inner evaluations (the body stoppers' t), grey for bodies that
    learned to the end, red up to a red cross where the body stopper halted the body; an
    audited halted body goes on dotted, as its shadow learning went on."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    n = len(variants)
    fig, axes = plt.subplots(1, n, figsize=(5.0 * n, 3.8), squeeze=False)
    for ax, (label, runs) in zip(axes[0], variants.items(), strict=True):
        run = min(runs, key=lambda r: r.seed)
        with Store.open(run.path) as s:
            bodies, audits = s.bodies(), s.audits()
        shadow = {(a.generation, a.idx): a.learning_curve for a in audits}
        halts = 0
        for b in bodies:
            c = b.learning_curve
            if c is None or not len(c):
                continue
            c = np.where(np.isfinite(c), c, np.nan)
            stopped = b.outcome == STOPPED
            x = np.arange(1, len(c) + 1)
            ax.plot(x, c, color="tab:red" if stopped else "0.45",
                    alpha=0.5 if stopped else 0.35, lw=0.9)
            if not stopped:
                continue
            halts += 1
            ax.plot([x[-1]], [c[-1]], "x", color="tab:red", ms=6, mew=1.5)
            on = shadow.get((b.generation, b.idx))
            if on is not None and len(on) > len(c):
                tail = np.where(np.isfinite(on), on, np.nan)[len(c) - 1:]
                ax.plot(np.arange(len(c), len(on) + 1), tail, ":", color="tab:red", lw=0.9,
                        alpha=0.7)
        ax.set_title(f"{label} (seed {run.seed}): {len(bodies)} bodies, {halts} halted",
                     fontsize=9)
        ax.set_xlabel("inner evaluation")
        ax.set_ylabel("best eligible inner fitness")
    fig.suptitle("Learning curves, one run per arm (red x: halted by the body stopper; dotted: "
                 "the audit's shadow learning on)", fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _task_of(path: Path) -> dict:
    with Store.open(path) as store:
        return dict(store.run_meta().config.get("task", {}))


def best_body_gif(runs: list[RunData], path: Path, frames: int | None = None) -> Picture | None:
    """A GIF of the best body (with its learned controller) of the arm's best run, its whole
    episode unless ``frames`` says fewer (``arms.walk_gif``), with the words that say so; for
    arena bodies a PNG of the body beside the arena with its visited cells instead; for a world
    from outside, what it draws (``Problem.picture``)."""
    top = best_run(runs)
    if top is None:
        return None
    try:
        task = _task_of(top.path)
        if task.get("type") == "arena":  # a wheeled body: a picture with its coverage grid
            from gesp_evo.experiment.replay import show_body

            return show_body(task["arena"], top.path, path.with_suffix(".png")), ""
        if task.get("type") == "modular2d":
            return walk_gif(top, path, frames)
        pic = task_picture(top.path, path.with_suffix(""),  # a world from outside
                           PICTURE_FRAMES if frames is None else frames)
        return None if pic is None else (pic, "")
    except Exception as exc:  # a report without a GIF beats no report
        log.warning("no GIF for %s: %s", top.path, exc)
        return None
