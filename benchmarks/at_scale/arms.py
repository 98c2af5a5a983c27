"""The grid's arms and the cells' configs: what each arm overrides of its world's base config,
and how arms relate (the audited twin that repeats a run, the arm a saving is split against).

The method, the arms and why each is there: ``benchmarks/stoppers_at_scale.py``'s docstring.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
from typing import Any

import body_stoppers as bs
import yaml

from at_scale import ROOT
from gesp_evo.experiment.config import anchor_paths, apply_overrides
from gesp_evo.stopping.gesp import DEFAULT_GRACE_FRACTION

#: a Standard run finishes at least this many bodies within its budget (the module docstring)
MIN_BODIES = 25
SEEDS = {"2d": 10, "arena": 5}
#: the issue's acceptance targets of the compound savings
TARGETS = {"2d": 10.0, "arena": 4.0}
#: the acceptance's bound on every audited false-stop rate of an arm that meets its target
MAX_FALSE_STOPS = 0.05
#: the run budgets, simulated steps (the module docstring has the arithmetic)
BUDGETS = {"2d": 3_000_000, "arena": 150_000}
#: The compound arms (``inner+*``) put their body stopper over the simple-rule GESP in both
#: worlds. body_stoppers.py's 2D world keeps the paper rule inside (the nested configs' rule);
#: its tables showed the simple rule inside saving the most in 2D, and ``gesp_paper`` against
#: ``gesp_simple`` here measures the two rules at scale. The arena's inner GESP is the simple
#: rule already.
INNER_RULE = "simple"
#: the world's best arm at toy scale (body_stoppers.py's tables), the base of ``best+inherit``
BEST = {"2d": "gesp_simple", "arena": "inner+rungs"}
#: an arm's override value that removes the key (e.g. the knob a risk budget moves)
DROP = "<drop>"


class ByWorld(dict[str, Any]):
    """An arm's override value that differs between the worlds (``{world: value}``)."""


#: how often the inner risk arm audits a stop: every 20th in the arena; every 5th in 2D, where
#: each grace of 0.2 to 0.4 t_max lost about one audited solution in ten (the first four seeds
#: at every 20th), so a 5 % budget is reached only several settings up the ladder and 20 audits
#: per setting must come within a few generations for the walk to settle inside one run
RISK_INNER_AUDIT_EVERY = ByWorld({"2d": 5, "arena": 20})
#: name -> (an arm of body_stoppers.arms, or "best" for ``BEST``; dotted overrides on top of it,
#: ``DROP`` removing a key). A risk-budget arm is one more line, e.g.
#: ``"inner+percentile+risk": ("inner+percentile", {"nested.body_stopper.q": DROP,
#: "nested.body_stopper.risk": 0.05})``
ARMS: dict[str, tuple[str, dict[str, Any]]] = {
    "standard": ("standard", {}),
    "gesp_paper": ("gesp_paper", {}),
    "gesp_simple": ("gesp_simple", {}),
    "inner+percentile": ("inner+percentile", {}),
    "inner+rungs": ("inner+rungs", {}),
    "best+inherit": ("best", {"nested.init": "inherit"}),
    # inheritance without any stopper: which part of best+inherit's saving is GESP's
    "standard+inherit": ("standard", {"nested.init": "inherit"}),
    # the fixed rules' inner false-stop rates: their runs bit for bit, plus audits
    "gesp_simple+audit": ("gesp_simple", {"nested.inner_audit": {"every": 40}}),
    "gesp_paper+audit": ("gesp_paper", {"nested.inner_audit": {"every": 40}}),
    "best+inherit+audit": ("best", {"nested.init": "inherit", "nested.inner_audit": {"every": 40}}),
    # risk budgets (docs/stopping.md, "Risk budget"): the inner GESP's grace, the body's q. The
    # GESP arms walk from 0.2, written out: the ladder's start when they first ran (0.5 since)
    "gesp_simple+risk": ("gesp_simple", {"stopper.t_grace": DROP, "stopper.grace_fraction": 0.2,
                                         "stopper.risk": 0.05,
                                         "nested.inner_audit": {"every": RISK_INNER_AUDIT_EVERY}}),
    # the same budget, the walk started at the ladder's conservative end (grace 0.9 t_max)
    "gesp_simple+risk+safe": ("gesp_simple", {"stopper.t_grace": DROP,
                                              "stopper.grace_fraction": 0.9,
                                              "stopper.risk": 0.05,
                                              "nested.inner_audit": {"every": RISK_INNER_AUDIT_EVERY}}),
    # the budget on the paper's rule, which stops only below min(ref[t], ref[t - g]): on a curve
    # that goes up and down, an early peak of the reference alone does not stop an evaluation,
    # as it does under the simple rule's ref[t - g] (at every grace, in 2D)
    "gesp_paper+risk": ("gesp_paper", {"stopper.t_grace": DROP, "stopper.grace_fraction": 0.2,
                                       "stopper.risk": 0.05,
                                       "nested.inner_audit": {"every": RISK_INNER_AUDIT_EVERY}}),
    "inner+percentile+risk": ("inner+percentile", {"nested.body_stopper.q": DROP,
                                                   "nested.body_stopper.risk": 0.05}),
}
# the one inner budget that held in 2D, with inheritance (best+inherit's other part)
ARMS["gesp_paper+risk+inherit"] = ("gesp_paper", {**ARMS["gesp_paper+risk"][1],
                                                  "nested.init": "inherit"})
# the same, the walk started at grace 0.5 t_max: with inheritance the start 0.2 lost 6.7 % of its
# audited stops and 0.75 and 0.9 none of 124, so a start between them, climbing toward 0.2 only
# on its own audits
ARMS["gesp_paper+risk+inherit+from0.5"] = ("gesp_paper", {**ARMS["gesp_paper+risk+inherit"][1],
                                                          "stopper.grace_fraction": 0.5})
# and without inheritance: whether the start 0.5 is the better one there too
ARMS["gesp_paper+risk+from0.5"] = ("gesp_paper", {**ARMS["gesp_paper+risk"][1],
                                                  "stopper.grace_fraction": 0.5})


def world(name: str) -> Any:
    """The world at scale: body_stoppers.py's, at its base config's own episode length (no task
    override) and this grid's budget."""
    w = bs.WORLDS[name]
    cfg = yaml.safe_load((ROOT / w.base).read_text())
    scaled = dataclasses.replace(w, t_max=int(cfg["task"]["t_max"]), steps=BUDGETS[name], task={},
                                 inner_gesp={**w.inner_gesp, "rule": INNER_RULE})
    assert scaled.steps >= MIN_BODIES * scaled.inner * scaled.t_max, name
    return scaled


def arm_overrides(world_name: str, arm: str) -> list[dict[str, Any]]:
    """The arm's overrides of the base config, applied in order (its base arm, then its own)."""
    base, extra = ARMS[arm]
    w = world(world_name)
    return [bs.arms(w)[BEST[world_name] if base == "best" else base], _in_world(extra, world_name)]


def _in_world(value: Any, world_name: str) -> Any:
    """``value`` with every ``ByWorld`` in it replaced by the world's entry."""
    if isinstance(value, ByWorld):
        return value[world_name]
    if isinstance(value, dict):
        return {k: _in_world(v, world_name) for k, v in value.items()}
    return value


def cell_config(world_name: str, arm: str, seed: int,
                extra: dict[str, Any] | None = None) -> dict[str, Any]:
    """The cell's raw config: the base file, the world's settings, the arm, ``extra`` (``--set``),
    the seed and the cell's name."""
    w = world(world_name)
    data = yaml.safe_load((ROOT / w.base).read_text())
    data = anchor_paths(data, (ROOT / w.base).parent)
    data = apply_overrides(data, {"budget.steps": w.steps, "learner.mu": w.mu,
                                  "learner.lambda": w.lam, "nested.learner.popsize": w.popsize,
                                  "reevaluate.final_episodes": 1, **w.task})
    for ov in arm_overrides(world_name, arm):
        data = overlay(data, ov)
    data = apply_overrides(data, {**(extra or {}), "seed": seed})
    data["name"] = f"{world_name}__{arm}__seed{seed}"
    return data


def overlay(data: dict[str, Any], overrides: dict[str, Any]) -> dict[str, Any]:
    """``data`` with dotted ``overrides`` applied in order, a ``DROP`` value removing its key."""
    for key, value in overrides.items():
        if value == DROP:
            *path, last = key.split(".")
            data = apply_overrides(data, {})  # a copy
            node = data
            for part in path:
                node = node.get(part) or {}
            node.pop(last, None)
        else:
            data = apply_overrides(data, {key: value})
    return data


def digest(raw: dict[str, Any]) -> str:
    """The config digest of a cell: sha256 of its raw config as canonical JSON, 16 hex digits."""
    text = json.dumps(raw, sort_keys=True, separators=(",", ":"), default=str)
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def audited_twin(arm: str) -> str | None:
    """The arm that runs ``arm``'s run bit for bit plus an inner audit (``gesp_simple`` ->
    ``gesp_simple+audit``), whose audits stand for ``arm``'s inner stops; None: there is none."""
    base, extra = ARMS.get(arm, (arm, {}))
    return next((a for a, (b, e) in ARMS.items() if a != arm and b == base
                 and "nested.inner_audit" in e
                 and {k: v for k, v in e.items() if k != "nested.inner_audit"} == extra), None)



#: the start other starts are set against: GESP's everyday grace, where the grid's first risk
#: arms walked from
EVERYDAY_START = {"grace_fraction": DEFAULT_GRACE_FRACTION}


def start_knob(arm: str) -> str | None:
    """``knob value`` of a risk arm whose walk starts elsewhere than ``EVERYDAY_START`` (None:
    not a risk arm, or one that starts there)."""
    extra = ARMS[arm][1]
    if not any(k.endswith(".risk") for k in extra):
        return None
    given = [(k.rsplit(".", 1)[1], v) for k, v in extra.items()
             if k.rsplit(".", 1)[1] in EVERYDAY_START and v != DROP
             and v != EVERYDAY_START[k.rsplit(".", 1)[1]]]
    return f"{given[0][0]} {given[0][1]:g}" if given else None


def _start_twin(arm: str) -> str | None:
    """The arm equal to ``arm`` but for the walk's start, which is ``EVERYDAY_START`` (None:
    ``arm`` starts there itself, or no such arm is in the grid)."""
    if start_knob(arm) is None:
        return None
    base, extra = ARMS[arm]
    everyday = {k: EVERYDAY_START.get(k.rsplit(".", 1)[1], v) for k, v in extra.items()}
    return next((a for a, (b, e) in ARMS.items() if a != arm and b == base and e == everyday),
                None)


def reference_arm(world_name: str, arm: str) -> tuple[str, str] | None:
    """The arm whose saving ``arm`` builds on, and what the ratio of the two measures (None:
    Standard, or an arm that repeats its reference's run, as ``gesp_simple+audit``)."""
    base, extra = ARMS[arm]
    if arm == "standard" or (base == arm and not arm.startswith("inner+")):
        return ("standard", "the inner level") if arm != "standard" else None
    risk = any(k.endswith(".risk") for k in extra)
    if "nested.inner_audit" in extra and not risk:  # the same run plus audits
        return None
    start = _start_twin(arm)
    if start is not None:  # the same budget from the everyday start
        return start, f"the walk's start at {start_knob(arm)}"
    if "nested.init" in extra:  # against the same arm without inheritance
        rest = {k: v for k, v in extra.items() if k != "nested.init"}
        same = BEST[world_name] if base == "best" else next(
            a for a, (b, e) in ARMS.items() if b == base and e == rest)
        return same, "init: inherit"
    if risk:
        return base, "the risk budget over the fixed knob"
    return f"gesp_{INNER_RULE}", "the body stopper over the inner GESP alone"


def references(world_name: str, arm: str) -> list[tuple[str, str]]:
    """Every arm ``arm``'s saving is split against: its ``reference_arm``, and for a stopping arm
    with an ``init`` the Standard arm of the same init (the stoppers' part under that init);
    none for an arm that repeats another's run."""
    ref = reference_arm(world_name, arm)
    out = [] if ref is None else [ref]
    base, extra = ARMS[arm]
    if ref is not None and base != "standard" and "nested.init" in extra:
        same = {"nested.init": extra["nested.init"]}
        out += [(a, f"the stoppers under init: {same['nested.init']}") for a, (b, e) in ARMS.items()
                if b == "standard" and e == same]
    return out


