"""Shadow replay of body stoppers on nested runs that stored complete learning curves.

A nested run without a body stopper (Standard, or GESP on the inner evaluations only) learned
every body to the end of its inner budget and stored each body's whole learning curve
(``bodies.learning_curve``: ``f(t)``, the best eligible inner fitness after ``t`` inner
evaluations) and each inner evaluation's steps (``inner_evaluations``). Replaying a body
stopper on those curves answers offline what it would have saved and what it would have thrown
away, for any number of settings, without running anything.

The replay is the live outer loop's (``gesp_evo.experiment.loop.run_generation`` driving
``gesp_evo.experiment.nested``): bodies in submission order, cut per outer generation into
chunks of ``nested.body_stopper_sync`` bodies (default: the whole generation) that share one
frozen copy of the stopper; each body's ``begin``, then ``report(t, f(t))`` after every inner
evaluation, the last one included; after the chunk, ``end`` in submission order with the body's
evaluation as the stopper would have left it (truncated at the halt, its stop's eligibility).
A body with no joint (one evaluation, no inner learning) or one that could not be built is never
reported on, as live. The stoppers are the library's own, built by the registry from configs
validated by the same schema as ``nested.body_stopper``, so nothing re-implements a rule.

A halted body is a *false stop* when its finished fitness (the stored one: it learned to the
end) is strictly better than the best usable body fitness of the chunks before its own, which is
what the live audit compares (``gesp_evo.analysis.audit``), and the regret is by how much.

A body stopper under a risk budget (``risk:``, docs/stopping.md) is replayed as it runs live,
its setting chosen before each outer generation by ``gesp_evo.stopping.risk.replay``, with every
halted body audited (its finished fitness is stored, so the replay needs no ``nested.audit``).

Assumption, as in the flat shadow replay: the search does not change when stopping is switched
on. Live, a halted body's lower or ineligible fitness changes which bodies the outer learner
breeds next (and, with ``init: inherit``/``archive``, which controllers they start from), so
the replay is exact only as far as the live run's bodies are the stored ones: the whole first
outer generation (asked before any body is learned), and on for as long as evolution agrees.
"""

from __future__ import annotations

import math
from collections import defaultdict
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from gesp_evo.analysis.audit import AuditSummary, false_stop_rate
from gesp_evo.errors import ConfigError, StoreError
from gesp_evo.evaluation import Evaluation
from gesp_evo.stopping import FAILED, STOPPED, Outcome, Stopper, usable
from gesp_evo.stopping import sign as direction_sign
from gesp_evo.stopping.base import as_outcome
from gesp_evo.stopping.calibrated import Calibrated
from gesp_evo.stopping.risk import false_stop, replay


@dataclass(frozen=True)
class StoredBody:
    """One body of a nested run as stored, learned to the end of its inner budget."""

    generation: int
    idx: int
    fitness: float
    outcome: Outcome
    eligible: bool
    #: the learning curve f(1..n), one value per inner evaluation
    curve: np.ndarray
    #: the simulated steps of each inner evaluation
    inner_steps: np.ndarray
    #: the live loop reported this body's curve to the body stopper (False: a body with no
    #: joint, learned by one evaluation, or one that could not be built)
    reported: bool

    @property
    def steps(self) -> int:
        return int(self.inner_steps.sum())


@dataclass
class NestedRun:
    """A nested run's bodies in submission order, with what the replay needs of its config."""

    path: Path
    name: str
    seed: int
    direction: str
    panel: str
    #: the run's validated-on-load ``nested`` section as written (the replayed stoppers are
    #: validated inside a copy of it)
    nested: dict[str, Any]
    sync: int | None
    t_max: int
    bodies: list[StoredBody]

    @property
    def sign(self) -> float:
        return direction_sign(self.direction)


def load_nested(path: str | Path) -> NestedRun:
    """Read a nested run whose bodies all learned to the end; a flat run, a run that had a
    body stopper or one whose body fitness is re-evaluated is a one-line StoreError naming it."""
    from gesp_evo.analysis.shadow import panel_of
    from gesp_evo.experiment.store import Store

    with Store.open(path) as store:
        meta = store.run_meta()
        bodies = store.bodies()
        inner = store.inner_evaluations()
    where = Path(store.path).parent
    cfg = meta.config
    nested = cfg.get("nested")
    if not meta.nested or not nested:
        raise StoreError(f"{where}: not a nested run (--body-stopper replays body stoppers on "
                         "nested runs; replay a flat shadow run without it)")
    if nested.get("body_stopper") is not None or any(b.outcome == STOPPED for b in bodies):
        raise StoreError(f"{where}: this nested run had a body stopper, so its halted bodies' "
                         "learning curves are incomplete; replay on a run without "
                         "nested.body_stopper (e.g. Standard or inner GESP only)")
    if nested.get("body_fitness") == "reevaluated":
        raise StoreError(f"{where}: nested.body_fitness is reevaluated: a halted body's fitness "
                         "would be its controller re-evaluated, which the store does not have")
    steps_of: dict[int, list[int]] = defaultdict(list)
    for bid, s in zip(inner.body_id, inner.steps, strict=True):
        steps_of[int(bid)].append(int(s))
    out = []
    for b in bodies:
        curve = np.zeros(0) if b.learning_curve is None else np.asarray(b.learning_curve)
        steps = np.asarray(steps_of.get(b.evaluation_id, []), dtype=np.int64)
        if len(steps) != len(curve):
            raise StoreError(f"{where}: body {b.generation}.{b.idx} has {len(curve)} "
                             f"learning-curve values but {len(steps)} inner evaluations")
        jointless = b.controller == []
        out.append(StoredBody(int(b.generation), int(b.idx), float(b.fitness),
                              as_outcome(str(b.outcome)), bool(b.eligible), curve, steps,
                              reported=len(curve) > 0 and not jointless))
    budget = nested.get("budget") or {}
    return NestedRun(path=where, name=meta.name, seed=meta.seed,
                     direction=meta.direction, panel=panel_of(cfg.get("task", {})),
                     nested=nested, sync=nested.get("body_stopper_sync"),
                     t_max=int(budget.get("evaluations") or 0), bodies=out)


# -- the body stoppers to replay ---------------------------------------------------------------
def _mappings(text: str) -> list[Any]:
    """``--body-stopper``'s value: YAML of a mapping or a list of them, or a YAML file of one."""
    import yaml

    path = Path(text)
    source = f"--body-stopper {text!r}"
    if path.is_file():
        source, text = f"{path}", path.read_text()
    elif text.endswith((".yaml", ".yml")):
        raise ConfigError(f"--body-stopper: no such file: {path}")
    try:
        data = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        first = str(exc).splitlines()[0]
        raise ConfigError(f"{source}: not YAML ({first})") from None
    items = data if isinstance(data, list) else [data]
    if not items or not all(isinstance(x, dict) for x in items):
        raise ConfigError(f"{source}: expected a body stopper mapping such as "
                          "'{type: no_gain, ratio: 0.5}', or a list of them")
    return items


def parse_body_stoppers(texts: Sequence[str]) -> list[dict[str, Any]]:
    """Every ``--body-stopper`` value's configs, each validated as a ``nested.body_stopper``
    would be (``gesp_evo.experiment.config.StopperConfig``); a bad one is a one-line
    ConfigError naming it and the field."""
    from pydantic import TypeAdapter, ValidationError

    from gesp_evo.experiment import config as C

    adapter: TypeAdapter[Any] = TypeAdapter(C.StopperConfig)
    out = []
    for text in texts:
        for cfg in _mappings(text):
            try:
                model = adapter.validate_python(cfg)
            except ValidationError as exc:
                raise ConfigError(C.format_error(exc, f"--body-stopper {_flow(cfg)}")) from None
            if any(isinstance(s, C.NoMovementConfig) for s in model.leaves()):
                raise ConfigError(f"--body-stopper {_flow(cfg)}: no_movement reads a step's info, "
                                  "which a learning curve does not have")
            out.append(cfg)
    return out


def _flow(cfg: Any) -> str:
    import yaml

    return str(yaml.safe_dump(cfg, default_flow_style=True, sort_keys=False, width=10**6)).strip()


def build_for(run: NestedRun, cfg: dict[str, Any]) -> Stopper:
    """``cfg`` as ``run``'s ``nested.body_stopper``, validated inside the run's own ``nested``
    section (so e.g. gesp's need for ``budget.evaluations`` holds as in a config), built as
    ``NestedLevel`` builds it."""
    from pydantic import ValidationError

    from gesp_evo.experiment import config as C
    from gesp_evo.experiment.registry import build_body_stopper

    # every halted body's finished curve is stored: the replay audits each (``replay_bodies``)
    audit = {"every": 1} if _has_risk(cfg) else None
    try:
        nested = C.NestedConfig.model_validate({**run.nested, "body_stopper": cfg, "audit": audit,
                                                "inner_audit": None})
    except ValidationError as exc:
        raise ConfigError(C.format_error(exc, f"--body-stopper {_flow(cfg)} on {run.path}")
                          ) from None
    assert nested.body_stopper is not None
    return build_body_stopper(nested.body_stopper, int(nested.budget.evaluations or 0),
                              run.direction)


def _has_risk(cfg: dict[str, Any]) -> bool:
    """Whether a body stopper config as written (a leaf or an ``any_of``) names a risk."""
    return cfg.get("risk") is not None or any(
        isinstance(s, dict) and s.get("risk") is not None for s in cfg.get("stoppers") or [])


# -- the replay --------------------------------------------------------------------------------
@dataclass(frozen=True)
class BodyDecision:
    """How one body's learning would have ended under the replayed body stopper."""

    generation: int
    idx: int
    #: the inner evaluation after which the stopper halted it (None: it learned to the end)
    halted_at: int | None
    fitness: float
    outcome: str
    eligible: bool
    inner_evaluations: int
    steps: int
    #: what the stored run did: learned to the end
    full_fitness: float
    full_inner_evaluations: int
    full_steps: int
    #: the best usable body fitness of the chunks before this body's (None: none yet)
    best_known: float | None

    @property
    def halted(self) -> bool:
        return self.halted_at is not None and self.outcome == STOPPED


def replay_bodies(run: NestedRun, stopper: Stopper, sync: int | None = -1) -> list[BodyDecision]:
    """``stopper``'s decision on every body of ``run``, in submission order (see the module
    docstring). ``sync``: bodies sharing one frozen copy (-1: the run's own
    ``nested.body_stopper_sync``; None: a whole outer generation)."""
    if sync == -1:
        sync = run.sync
    out: list[BodyDecision] = []
    bodies = run.bodies
    known: float | None = None
    lo = 0
    while lo < len(bodies):
        hi = lo
        while hi < len(bodies) and bodies[hi].generation == bodies[lo].generation:
            hi += 1
        if isinstance(stopper, Calibrated):  # a risk budget: this generation's setting
            _retune(stopper, bodies[lo].generation, out, run.direction)
        step = sync or max(hi - lo, 1)
        for c0 in range(lo, hi, step):
            frozen = stopper.frozen()
            chunk = [_decide(b, frozen, known) for b in bodies[c0:min(c0 + step, hi)]]
            for d, ev in chunk:  # end in submission order, after the chunk, as the loop does
                stopper.end(ev)
                out.append(d)
                if usable(d) and (known is None or run.sign * d.fitness > run.sign * known):
                    known = d.fitness
        lo = hi
    return out


def _retune(stopper: Calibrated, generation: int, decided: Sequence[BodyDecision],
            direction: str) -> None:
    """The setting of ``generation`` under the stopper's risk budget, every halted body so far
    audited (its finished fitness is the stored one), by the live rule
    (``gesp_evo.stopping.risk.replay``)."""
    flags = [(d.generation, flag) for d in decided if d.halted
             and (flag := false_stop(d.full_fitness, d.best_known, direction)) is not None]
    step = replay(stopper.ladder, stopper.risk, flags, generation + 1)[-1]
    stopper.retune(stopper.ladder.setting(step.index))


def _decide(b: StoredBody, frozen: Stopper, known: float | None
            ) -> tuple[BodyDecision, Evaluation]:
    halted_at = None
    fired: Stopper | None = None
    if b.reported:
        frozen.begin()
        report = frozen.report
        for t in range(1, len(b.curve) + 1):
            if report(t, float(b.curve[t - 1])):
                halted_at, fired = t, frozen.fired()
                break
    full = (b.fitness, len(b.curve), b.steps)
    if fired is None or halted_at is None:
        d = BodyDecision(b.generation, b.idx, None, b.fitness, b.outcome, b.eligible,
                         len(b.curve), b.steps, *full, known)
        return d, Evaluation(b.fitness, b.steps, b.outcome, None, b.eligible, curve=b.curve)
    failed = b.outcome == FAILED  # no usable inner evaluation before the halt: failed, as live
    outcome: Outcome = FAILED if failed else STOPPED
    eligible = bool(fired.eligible_when_stopped) and not failed
    f = float(b.curve[halted_at - 1])
    steps = int(b.inner_steps[:halted_at].sum())
    d = BodyDecision(b.generation, b.idx, halted_at, f, outcome, eligible, halted_at, steps,
                     *full, known)
    return d, Evaluation(f, steps, outcome, fired.name, eligible, curve=b.curve[:halted_at])


# -- per stopper, over runs --------------------------------------------------------------------
@dataclass(frozen=True)
class NestedRow:
    """One body stopper replayed on the runs of one panel (counts pooled over the runs)."""

    panel: str
    setting: str
    runs: int
    bodies: int
    halted: int
    inner_evaluations: int
    inner_saved: int
    steps: int
    steps_saved: int
    audit: AuditSummary
    #: runs whose best body (stored) the replay halts
    best_halted: int


def summarize(panel: str, setting: str, runs: Sequence[NestedRun],
              decisions: Sequence[Sequence[BodyDecision]]) -> NestedRow:
    """What one body stopper's decisions on ``runs`` save and lose."""
    flat = [d for ds in decisions for d in ds]
    halted = [d for d in flat if d.halted]
    audit = false_stop_rate([{"best_known": d.best_known, "fitness": d.full_fitness}
                             for d in halted], runs[0].direction if runs else "maximize")
    best_halted = 0
    for run, ds in zip(runs, decisions, strict=True):
        top = _best_index(run)
        best_halted += top is not None and ds[top].halted
    return NestedRow(
        panel=panel, setting=setting, runs=len(runs), bodies=len(flat), halted=len(halted),
        inner_evaluations=sum(d.full_inner_evaluations for d in flat),
        inner_saved=sum(d.full_inner_evaluations - d.inner_evaluations for d in flat),
        steps=sum(d.full_steps for d in flat),
        steps_saved=sum(d.full_steps - d.steps for d in flat),
        audit=audit, best_halted=int(best_halted))


def _best_index(run: NestedRun) -> int | None:
    """The stored run's first best usable body."""
    best, at = -math.inf, None
    for i, b in enumerate(run.bodies):
        if usable(b) and run.sign * b.fitness > best:
            best, at = run.sign * b.fitness, i
    return at


def analyse_nested(paths: Sequence[str | Path], stoppers: Sequence[dict[str, Any]]
                   ) -> list[NestedRow]:
    """Replay every body stopper config in ``stoppers`` on every nested run under ``paths``;
    one row per panel and stopper. Every run and every config is checked before any replay,
    so a bad one is an error before anything is computed."""
    from gesp_evo.analysis.runs import find_stores

    runs = [load_nested(p) for p in find_stores(list(paths))]
    for r in runs:
        for cfg in stoppers:
            build_for(r, cfg)
    by_panel: dict[str, list[NestedRun]] = defaultdict(list)
    for r in runs:
        by_panel[r.panel].append(r)
    rows = []
    for panel, rs in by_panel.items():
        for cfg in stoppers:
            decisions = [replay_bodies(r, build_for(r, cfg)) for r in rs]
            rows.append(summarize(panel, _flow(cfg), rs, decisions))
    return rows


def _share(part: int, whole: int) -> str:
    return f"{part:,} ({100 * part / max(whole, 1):.0f} %)"


def markdown(rows: Sequence[NestedRow]) -> str:
    """The replay's table: per panel and body stopper, what it halts, saves and loses."""
    lines = ["| panel | body stopper | runs | bodies halted | inner evaluations saved | "
             "steps saved | false stops (95 % Wilson interval) | regret mean / max | "
             "runs whose best body it halts |", "|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        a = r.audit
        false = ("n/a (no halt after a best body was known)" if a.rate is None else
                 f"{a.false_stops}/{a.n} = {a.rate:.3g} [{a.low:.3g}, {a.high:.3g}]")
        regret = "-" if a.regret_mean is None else f"{a.regret_mean:.4g} / {a.regret_max:.4g}"
        lines.append(f"| {r.panel} | `{r.setting}` | {r.runs} | {r.halted}/{r.bodies} | "
                     f"{_share(r.inner_saved, r.inner_evaluations)} | "
                     f"{_share(r.steps_saved, r.steps)} | {false} | {regret} | "
                     f"{r.best_halted}/{r.runs} |")
    return "\n".join(lines) + "\n"


def plot(rows: Sequence[NestedRow], path: str | Path) -> Path:
    """Steps computed against the false-stop rate (with its Wilson interval), one point per
    body stopper, one axis per panel: the trade-off a body stopper makes."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    panels = list(dict.fromkeys(r.panel for r in rows))
    n = max(len(panels), 1)
    fig = Figure(figsize=(5.2 * n, 4.0))
    FigureCanvasAgg(fig)
    for k, panel in enumerate(panels):
        ax = fig.add_subplot(1, n, k + 1)
        for j, r in enumerate(x for x in rows if x.panel == panel):
            computed = 1 - r.steps_saved / max(r.steps, 1)
            a = r.audit
            if a.rate is None:
                ax.plot([computed], [0.0], "o", mfc="none", color=f"C{j}",
                        label=f"{r.setting} (no comparable halt)")
                continue
            # the Wilson bounds bracket the rate up to rounding: clip what rounding gives below 0
            err = [[max(a.rate - a.low, 0.0)], [max(a.high - a.rate, 0.0)]]
            ax.errorbar([computed], [a.rate], yerr=err,
                        fmt="o", color=f"C{j}", capsize=3, label=r.setting)
        ax.set_xlim(-0.03, 1.03)
        ax.set_ylim(-0.03, 1.03)
        ax.set_xlabel("steps computed (share of the stored run's)")
        ax.set_ylabel("false-stop rate (95 % Wilson interval)")
        ax.set_title(panel, fontsize=9)
        ax.grid(alpha=0.3)
        ax.legend(fontsize="x-small", loc="upper left")
    from gesp_evo.analysis.shadow import save_figure

    return save_figure(fig, path)
