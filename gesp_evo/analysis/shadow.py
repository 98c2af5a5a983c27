"""Shadow replay: what a stopper would have decided on a run that never stopped.

A shadow run (``output.shadow: true``) evaluates every candidate to the end and keeps each
evaluation's whole curve losslessly. Replaying a stopper on those curves answers, offline and for
any number of settings, the questions a researcher asks before adopting a stopping rule: how
much compute it would have saved, and how often it would have thrown away the best solution.
This is the paper's "closer look on t_grace" experiment, which assumes the search trajectory
does not change when stopping is switched on (so its "GESP improves result" is an upper bound).

The replay drives the library's own stoppers (``gesp_evo.stopping``, built from configs by the
registry) through the same contract and the same chunking as the live loop
(``gesp_evo.experiment.loop.run_generation``): every chunk of ``stopper_sync`` evaluations of a
generation sees one frozen copy, and ``end`` is applied in submission order to the evaluation as
the stopper would have left it (truncated, ineligible when GESP cut it). Nothing here
re-implements a stopping rule, so a replayed decision is the live decision for the same curve.

Assumption: the environment ends its episode at ``t_max`` itself (gymnasium's ``TimeLimit``
convention, which every world here follows), so the stopper was not asked at the last step of a
completed or terminated evaluation, exactly as in ``gesp_evo.evaluation.rollout``. A stopper that
reads the step ``info`` (``no_movement``) cannot be replayed: the store keeps only f[t].

Nested runs have their own replay, of body stoppers on the bodies' learning curves:
``gesp_evo.analysis.shadow_nested`` (``gesp-evo shadow --body-stopper``).
"""

from __future__ import annotations

import json
import logging
import math
from collections import defaultdict
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from gesp_evo.errors import ConfigError, MissingExtraError, StoreError
from gesp_evo.evaluation import Evaluation
from gesp_evo.stopping import FAILED, STOPPED, Stopper, usable
from gesp_evo.stopping import sign as direction_sign
from gesp_evo.stopping.base import as_outcome

log = logging.getLogger(__name__)

#: the t_grace fractions of the paper's t_grace experiments (of t_max; 1.0 = never stops)
PAPER_TGRACE = (0.0, 0.05, 0.2, 0.5, 1.0)


@dataclass
class ShadowRun:
    """A shadow run's evaluations, in submission order, with their whole curves."""

    path: Path
    name: str
    seed: int
    direction: str
    t_max: int
    sync: int | None
    task: dict[str, Any]
    stopper: dict[str, Any]
    generation: np.ndarray
    fitness: np.ndarray
    steps: np.ndarray
    outcome: np.ndarray
    eligible: np.ndarray
    curves: list[np.ndarray]

    @property
    def sign(self) -> float:
        return direction_sign(self.direction)

    @property
    def panel(self) -> str:
        """What the run solved (runs of one panel differ only in seed)."""
        return panel_of(self.task)


def panel_of(task: dict[str, Any]) -> str:
    """A run's panel from its task config: the world, the environment or terrain, the body
    encoding (``modular2d / rough_seed4 / lsystem``)."""
    where = task.get("env_id") or task.get("arena") or task.get("terrain") or ""
    genome = (task.get("genome") or {}).get("type")
    return " / ".join(str(x) for x in (task.get("type"), where, genome) if x)


@dataclass(frozen=True)
class Decision:
    """How one evaluation would have ended under the replayed stopper."""

    fitness: float
    steps: int
    outcome: str
    stopped_by: str | None
    eligible: bool


def load_shadow(path: str | Path) -> ShadowRun:
    """Read a shadow run's store; a run without whole curves is a StoreError that says so."""
    from gesp_evo.experiment.store import Store

    with Store.open(path) as store:
        meta = store.run_meta()
        cols = store.evaluations()
        curves = store.full_curves()
    if not meta.shadow or (len(curves) and any(c is None for c in curves)):
        raise StoreError(f"{path}: not a shadow run (run it with --set output.shadow=true to keep "
                         "every evaluation's whole curve)")
    cfg = meta.config
    return ShadowRun(
        path=Path(store.path).parent, name=meta.name, seed=meta.seed,
        direction=meta.direction, t_max=int(meta.entries["t_max"]),
        sync=cfg.get("stopper_sync"), task=cfg.get("task", {}),
        stopper=cfg.get("stopper") or {"type": "never"},
        generation=cols.generation, fitness=cols.fitness, steps=cols.steps,
        outcome=cols.outcome, eligible=cols.eligible.astype(bool),
        curves=[c for c in curves if c is not None],
    )


def build(stopper_cfg: dict[str, Any], t_max: int, direction: str) -> Stopper:
    """A library stopper from its config mapping (validated like a run's ``stopper``)."""
    from pydantic import TypeAdapter, ValidationError

    from gesp_evo.experiment import config as C
    from gesp_evo.experiment.registry import build_stopper

    try:
        model: C.StopperConfig = TypeAdapter(C.StopperConfig).validate_python(stopper_cfg)
    except ValidationError as exc:
        raise ConfigError(f"stopper {stopper_cfg!r}: {exc.errors()[0]['msg']}") from None
    if any(isinstance(s, C.NoMovementConfig) for s in model.leaves()):
        raise ConfigError("no_movement reads each step's info (the robot's displacement), which a "
                          "store does not keep; it cannot be replayed from f[t] curves")
    if C.risk_leaves(model):
        raise ConfigError(f"stopper {stopper_cfg!r}: risk: a risk budget moves its knob between "
                          "a nested run's outer generations; replay one on a nested run with "
                          "--body-stopper, or give the knob (e.g. grace_fraction) here")
    return build_stopper(model, t_max, direction)


def gesp_config(fraction: float, rule: str, base: dict[str, Any] | None = None) -> dict[str, Any]:
    """GESP at ``t_grace = fraction * t_max`` with ``rule``; the other GESP settings (k,
    Modification 1) come from ``base`` when it is a GESP config. A fraction of 1 or more is
    Standard (no evaluation can outlast its grace period), as in the paper."""
    if fraction >= 1.0:
        return {"type": "never"}
    cfg = {"type": "gesp", "grace_fraction": float(fraction), "rule": rule}
    if base and base.get("type") == "gesp":
        for key in ("k", "require_eligible"):
            if key in base:
                cfg[key] = base[key]
    return cfg


def _asked(outcome: str, n: int) -> int:
    """Steps at which the live rollout asked the stopper: not the last step of an evaluation the
    environment ended (it is honoured first), every recorded step of a failed one."""
    return n if outcome == FAILED else max(n - 1, 0)


def replay(run: ShadowRun, stopper: Stopper, sync: int | None = -1) -> list[Decision]:
    """``stopper``'s decision on every evaluation of ``run``, in order; ``stopper`` learns as it
    would have live (its ``end`` sees each evaluation as it would have ended). ``sync``: the
    evaluations sharing one frozen copy (-1: the run's own ``stopper_sync``; None: a whole
    generation)."""
    if sync == -1:
        sync = run.sync
    out: list[Decision] = []
    gens = run.generation
    n_all = len(gens)
    lo = 0
    while lo < n_all:
        hi = lo
        while hi < n_all and gens[hi] == gens[lo]:
            hi += 1
        step = sync or max(hi - lo, 1)
        for c0 in range(lo, hi, step):
            frozen = stopper.frozen()
            chunk = [_one(run, i, frozen) for i in range(c0, min(c0 + step, hi))]
            for d, ev in chunk:  # end in submission order, after the chunk, as the loop does
                stopper.end(ev)
                out.append(d)
        lo = hi
    return out


def _one(run: ShadowRun, i: int, frozen: Stopper) -> tuple[Decision, Evaluation]:
    curve = run.curves[i]
    outcome = as_outcome(str(run.outcome[i]))
    n = int(run.steps[i])
    frozen.begin()
    report = frozen.report
    for t in range(1, _asked(outcome, n) + 1):
        f = float(curve[t - 1])
        if report(t, f):
            fired = frozen.fired()
            d = Decision(f, t, STOPPED, fired.name, bool(fired.eligible_when_stopped))
            return d, Evaluation(f, t, STOPPED, fired.name, d.eligible, curve=curve[:t])
    d = Decision(float(run.fitness[i]), n, outcome, None, bool(run.eligible[i]))
    return d, Evaluation(d.fitness, n, outcome, None, d.eligible, curve=curve)


def _best(sign: float, evaluations: Sequence[Decision]) -> tuple[int | None, float]:
    """Index and value of the first best usable evaluation."""
    best_i, best_v = None, -math.inf
    for i, d in enumerate(evaluations):
        if usable(d) and sign * d.fitness > best_v:
            best_i, best_v = i, sign * d.fitness
    return best_i, sign * best_v


def _as_run(run: ShadowRun, k: int | None = None) -> list[Decision]:
    """The shadow run's first ``k`` evaluations (all: None) as they ended, no stopper replayed."""
    n = len(run.fitness) if k is None else k
    return [Decision(float(run.fitness[i]), int(run.steps[i]), str(run.outcome[i]), None,
                     bool(run.eligible[i])) for i in range(n)]


@dataclass
class Proportions:
    """The paper's three quantities for one run and one stopper setting."""

    best_not_missed: bool
    steps_computed: float
    improves: bool
    stopped_share: float


def proportions(run: ShadowRun, decisions: Sequence[Decision]) -> Proportions:
    """*Best solution not missed*: the replay's best eligible evaluation is the shadow run's.
    *Steps computed*: replayed steps over the shadow run's steps. *GESP improves result*: the
    replay's best is at least as good as the shadow run's best at equal compute (the shadow
    run's evaluations that fit in the replay's total steps)."""
    s = run.sign
    base_i, _ = _best(s, _as_run(run))
    rep_i, rep_v = _best(s, decisions)
    used = int(sum(d.steps for d in decisions))
    total = int(run.steps.sum())
    k = int(np.searchsorted(np.cumsum(run.steps), used, side="right"))
    _, base_at = _best(s, _as_run(run, k))
    improves = rep_i is not None and (not math.isfinite(base_at) or s * rep_v >= s * base_at)
    stopped = sum(d.outcome == STOPPED for d in decisions)
    return Proportions(best_not_missed=rep_i == base_i, steps_computed=used / max(total, 1),
                       improves=bool(improves), stopped_share=stopped / max(len(decisions), 1))


@dataclass
class Row:
    panel: str
    setting: str
    fraction: float | None
    rule: str | None
    runs: int
    best_not_missed: float
    steps_computed: float
    improves: float
    stopped_share: float


def analyse(paths: Sequence[str | Path], fractions: Sequence[float] = PAPER_TGRACE,
            rules: Sequence[str] = ("paper", "simple"),
            stoppers: Sequence[dict[str, Any]] = ()) -> list[Row]:
    """Replay GESP at every ``fractions`` x ``rules`` and every config in ``stoppers`` (plus the
    run's own configured stopper when it is neither Standard nor GESP) on every shadow run under
    ``paths``; one row per panel and setting, proportions over that panel's runs."""
    from gesp_evo.analysis.runs import find_stores

    runs = [load_shadow(p) for p in find_stores(list(paths))]
    by_panel: dict[str, list[ShadowRun]] = defaultdict(list)
    for r in runs:
        by_panel[r.panel].append(r)
    rows: list[Row] = []
    for panel, rs in by_panel.items():
        settings: list[tuple[str, float | None, str | None, dict[str, Any] | None]] = []
        for gesp_rule in rules:
            for fraction in fractions:
                settings.append((f"gesp {gesp_rule} t_grace={fraction:g}", fraction, gesp_rule, None))
        extra = list(stoppers)
        own = rs[0].stopper
        if own.get("type") not in ("never", "gesp") and own not in extra:
            try:  # the run's own stopper when it can be replayed (not one that reads info)
                build(own, rs[0].t_max, rs[0].direction)
                extra.append(own)
            except (ConfigError, MissingExtraError) as exc:
                log.warning("%s: the run's own stopper is not replayed: %s", panel, exc)
        for extra_cfg in extra:
            settings.append((json.dumps(extra_cfg, sort_keys=True), None, None, extra_cfg))
        for label, fr, rule, cfg in settings:
            props = []
            for r in rs:
                if cfg is None:  # a GESP setting: the run's own GESP options at this t_grace
                    assert fr is not None and rule is not None
                    c = gesp_config(fr, rule, r.stopper)
                else:
                    c = cfg
                props.append(proportions(r, replay(r, build(c, r.t_max, r.direction))))
            rows.append(Row(panel, label, fr, rule, len(rs),
                            float(np.mean([p.best_not_missed for p in props])),
                            float(np.mean([p.steps_computed for p in props])),
                            float(np.mean([p.improves for p in props])),
                            float(np.mean([p.stopped_share for p in props]))))
    return rows


def markdown(rows: Sequence[Row]) -> str:
    lines = ["| panel | setting | runs | best solution not missed | steps computed | "
             "GESP improves result | evaluations stopped |", "|---|---|---|---|---|---|---|"]
    for r in rows:
        lines.append(f"| {r.panel} | {r.setting} | {r.runs} | {r.best_not_missed:.2f} | "
                     f"{r.steps_computed:.3f} | {r.improves:.2f} | {100 * r.stopped_share:.0f} % |")
    return "\n".join(lines) + "\n"


def plot(rows: Sequence[Row], path: str | Path) -> Path:
    """The three proportions against t_grace / t_max, one panel per task and GESP rule (the
    paper's figure of the closer look on t_grace)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    keys = sorted({(r.panel, r.rule) for r in rows if r.rule is not None})
    n = max(len(keys), 1)
    fig = Figure(figsize=(4.6 * n, 3.6))
    FigureCanvasAgg(fig)
    for k, (panel, rule) in enumerate(keys):
        ax = fig.add_subplot(1, n, k + 1)
        pts = sorted((r for r in rows if (r.panel, r.rule) == (panel, rule)),
                     key=lambda r: r.fraction or 0.0)
        x = [math.nan if r.fraction is None else r.fraction for r in pts]
        for attr, label, style in (("best_not_missed", "best solution not missed", "o-"),
                                   ("steps_computed", "steps computed", "s-"),
                                   ("improves", "GESP improves result", "^-")):
            ax.plot(x, [getattr(r, attr) for r in pts], style, label=label, ms=4)
        ax.set_ylim(-0.03, 1.03)
        ax.set_xlabel("t_grace / t_max")
        ax.set_title(f"{panel}\nrule {rule}, {pts[0].runs} run(s)", fontsize=9)
        ax.grid(alpha=0.3)
        if k == 0:
            ax.set_ylabel("proportion")
            ax.legend(fontsize="small", loc="lower right")
    return save_figure(fig, path)


def save_figure(fig: Any, path: str | Path) -> Path:
    """Lay ``fig`` out and write it to ``path`` (its directory made if missing) at 110 dpi."""
    fig.tight_layout()
    out = Path(path)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=110)
    return out
