"""Risk budgets (``risk:`` on the inner GESP and on a body stopper): the controller's rule, the
decisions of a live run recomputed from its stored audits and curves, serial = process(2),
kill + resume = uninterrupted, and the config's messages. Tiny 2D nested runs."""

from __future__ import annotations

import dataclasses
import math
import multiprocessing as mp
import os
import signal
from typing import Any

import numpy as np
import pytest

from gesp_evo.cli import main
from gesp_evo.experiment.config import load_experiment
from gesp_evo.experiment.runner import run_experiment
from gesp_evo.experiment.store import Store
from gesp_evo.stopping.body import Percentile, Rungs
from gesp_evo.stopping.calibrated import Calibrated
from gesp_evo.stopping.risk import LADDERS, Ladder, n_min, next_index, over_budget, replay
from tests.body_stopper_runs import TINY, TWO_LEVEL, _no_gain, _percentile, _rungs, run
from tests.cli_checks import assert_run_refused, edited
from tests.store_dumps import store_digest

#: both levels under a budget of 0.5 (n_min 2), every stop audited: the settings move in 5
#: outer generations (2 + 4 * 4 bodies)
RISKY: dict[str, Any] = {
    "stopper": {"type": "gesp", "risk": 0.5}, "nested.inner_audit": {"every": 1},
    "nested.body_stopper": {"type": "percentile", "risk": 0.5, "startup": 1},
    "nested.audit": {"every": 1}, "budget.generations": 5,
}


# -- the rule, by hand ---------------------------------------------------------------------------
def test_n_min_and_the_budget_bound():
    assert [n_min(r) for r in (0.05, 0.1, 0.2, 0.3, 0.5, 0.9)] == [20, 10, 5, 4, 2, 2]
    assert not over_budget(20, 1, 0.05) and over_budget(20, 2, 0.05)
    assert over_budget(3, 2, 0.05)  # 2 false stops: more than 20 audits may hold
    assert not over_budget(3, 1, 0.05) and not over_budget(0, 0, 0.05)
    assert not over_budget(40, 2, 0.05) and over_budget(40, 3, 0.05)


@pytest.mark.parametrize("index, counts, expected", [
    (1, [(0, 0), (19, 0), (0, 0)], 1),   # fewer than n_min audits: stay
    (1, [(0, 0), (20, 1), (0, 0)], 2),   # 1/20 within 0.05: one more aggressive
    (1, [(0, 0), (20, 1), (4, 2)], 1),   # ... unless the next is over by its own counts
    (1, [(0, 0), (20, 1), (4, 1)], 2),   # 1 false stop in 4: not yet over (20 may hold 1)
    (1, [(0, 0), (20, 2), (0, 0)], 0),   # 2/20 over: one more conservative
    (1, [(0, 0), (2, 2), (0, 0)], 0),    # over before n_min: back at once
    (3, [(20, 0), (20, 1), (5, 0), (2, 2)], 1),  # back to the most aggressive proven one
    (2, [(0, 0), (0, 0), (2, 2)], 0),    # none proven: to the conservative end, not one step
    (2, [(0, 0), (20, 2), (2, 2)], 0),   # one over budget is not proven
    (0, [(5, 5), (0, 0), (0, 0)], 0),    # never past the conservative end
    (2, [(0, 0), (0, 0), (50, 0)], 2),   # nor the aggressive one
])
def test_next_index(index, counts, expected):
    assert next_index(index, counts, 0.05) == expected


def test_replay_walks_up_and_settles_below_a_setting_over_budget():
    ladder = Ladder("q", (10.0, 25.0, 50.0, 75.0), start=0)
    audits = ([(0, False)] * 2 + [(1, False)] * 2    # generations 0, 1 at index 0, then 1
              + [(2, True), (2, True)]               # index 2: over at once
              + [(3, False)] * 3)                    # back at 1, whose next is over
    steps = replay(ladder, 0.5, audits, 6)
    assert [s.index for s in steps] == [0, 1, 2, 1, 1, 1]
    assert [(s.audits, s.false_stops) for s in steps] == [(0, 0), (0, 0), (0, 0), (2, 0),
                                                          (5, 0), (5, 0)]


def test_the_ladders_run_from_conservative_to_aggressive_with_the_start_inside():
    assert LADDERS["gesp"].settings == (0.9, 0.75, 0.6, 0.5, 0.4, 0.3, 0.2, 0.1, 0.05, 0.025, 0.01)
    assert LADDERS["percentile"].settings == (10.0, 25.0, 40.0, 50.0, 60.0, 75.0)
    assert LADDERS["rungs"].settings == (2, 3, 4, 6)
    assert LADDERS["no_gain"].settings == (0.3, 0.5, 0.7, 0.8, 0.9)
    starts = {k: v.setting(v.start) for k, v in LADDERS.items()}
    assert starts == {"gesp": 0.5, "percentile": 25.0, "rungs": 3, "no_gain": 0.5}


def test_a_retuned_stopper_is_a_fresh_one_after_the_same_ends():
    class Ev:
        def __init__(self, curve: list[float]) -> None:
            self.curve, self.fitness, self.steps = curve, curve[-1], len(curve)
            self.outcome, self.eligible = "completed", True

    curves = [[1.0, 2, 3, 4, 5, 6, 7, 8, 9], [0.5, 1, 1, 2, 2, 2, 3, 3, 3], [2.0, 2, 2, 4, 4, 9, 9, 9, 9]]
    etas = Ladder("eta", (2, 3, 4), start=0)
    c = Calibrated(lambda eta: Rungs(eta=int(eta)), etas, 0.1)
    for cv in curves:
        c.end(Ev(cv))
    c.retune(3)
    fresh = Rungs(eta=3)
    for cv in curves:
        fresh.end(Ev(cv))
    assert (c.inner.decision_points, c.inner.bounds) == (fresh.decision_points, fresh.bounds)
    assert c.name == "rungs" and c.frozen().bounds == fresh.bounds
    back = Calibrated(lambda eta: Rungs(eta=int(eta)), etas, 0.1)
    back.load_state_dict(c.state_dict())
    assert back.setting == 3 and back.inner.bounds == fresh.bounds
    qs = LADDERS["percentile"]
    p = Calibrated(lambda q: Percentile(q), qs, 0.1)
    p.end(Ev([1.0, -math.inf]))  # an infinity survives the checkpoint's JSON
    q = Calibrated(lambda q: Percentile(q), qs, 0.1)
    q.load_state_dict(p.state_dict())
    assert q.history[0].curve == [1.0, -math.inf]



@pytest.mark.parametrize("given, rule", [(None, "paper"), ("simple", "simple"), ("paper", "paper")])
def test_gesp_under_a_risk_budget_runs_the_papers_rule_unless_its_config_names_one(given, rule):
    """The inner GESP of a generation (built from ``at_setting``) and GESP as a body stopper
    (``Calibrated``, at its start); without a budget the same config takes GESP's default."""
    from pydantic import TypeAdapter

    from gesp_evo.experiment import config as C
    from gesp_evo.experiment.registry import build_body_stopper, build_stopper
    from gesp_evo.stopping.gesp import DEFAULT_RULE

    leaf = TypeAdapter(C.leaf_union())
    named = {} if given is None else {"rule": given}
    budgeted = leaf.validate_python({"type": "gesp", "risk": 0.05, **named})
    assert build_stopper(C.at_setting(budgeted, 0.3), 300).rule == rule
    assert build_body_stopper(budgeted, 40).inner.rule == rule
    plain = leaf.validate_python({"type": "gesp", "grace_fraction": 0.3, **named})
    assert build_stopper(plain, 300).rule == (given or DEFAULT_RULE) == (given or "simple")

# -- a live run against the rule ----------------------------------------------------------------
def _rule(flags: list[tuple[int, bool]], ladder: Ladder, risk: float, generations: int
          ) -> list[int]:
    """The documented rule, written out again: each generation's ladder index."""
    need = math.ceil(1 / risk - 1e-9)

    def over(n: int, x: int) -> bool:
        return x > risk * max(n, need)

    n = [0] * len(ladder.settings)
    x = [0] * len(ladder.settings)
    i, out = ladder.start, []
    for g in range(generations):
        out.append(i)
        mine = [f for h, f in flags if h == g]
        n[i] += len(mine)
        x[i] += sum(mine)
        if over(n[i], x[i]):
            i = max([j for j in range(i) if n[j] >= need and not over(n[j], x[j])], default=0)
        elif n[i] >= need and i + 1 < len(n) and not over(n[i + 1], x[i + 1]):
            i += 1
    return out


def _flags(audits: list[Any]) -> list[tuple[int, bool]]:
    return [(a.generation, a.fitness > a.best_known) for a in audits if a.best_known is not None]


@pytest.mark.parametrize("start", [None, (0.5, 50.0)], ids=["default-start", "given-start"])
def test_the_live_settings_and_decisions_follow_the_documented_rule(tmp_path, start):
    """The walk from the ladders' documented starts, and from the knobs a config gives with its
    risk (grace_fraction 0.5, q 50): the start of the walk."""
    over = dict(RISKY)
    ladders = {"inner": LADDERS["gesp"], "body": LADDERS["percentile"]}
    if start is not None:
        over["stopper"] = {**RISKY["stopper"], "grace_fraction": start[0]}
        over["nested.body_stopper"] = {**RISKY["nested.body_stopper"], "q": start[1]}
        ladders = {k: dataclasses.replace(v, start=v.settings.index(x))
                   for (k, v), x in zip(ladders.items(), start, strict=True)}
    db, _ = run(tmp_path, "risky", **over)
    with Store.open(db) as st:
        log, inner, body, bodies = st.risk_log(), st.inner_audits(), st.audits(), st.bodies()
        ev = st.inner_evaluations()
    settings = {(r.generation, r.level): r.setting for r in log}
    if start is not None:
        assert (settings[(0, "inner")], settings[(0, "body")]) == start
    for level, audits in (("inner", inner), ("body", body)):
        ladder = ladders[level]
        expected = [ladder.setting(i) for i in _rule(_flags(audits), ladder, 0.5, 5)]
        assert [settings[(g, level)] for g in range(5)] == expected
        assert len(set(expected)) >= 2, f"the {level} setting should have moved"
    # every inner audit records the t_grace its generation's GESP stopped under
    for a in inner:
        assert a.setting == round(settings[(a.generation, "inner")] * 300)
    # no inner evaluation of a body stopped before its generation's grace period ended
    gen = {b.evaluation_id: b.generation for b in bodies}
    for j in np.flatnonzero(ev.outcome == "stopped"):
        assert ev.steps[j] > round(settings[(gen[int(ev.body_id[j])], "inner")] * 300)
    # each body's halt, recomputed with its generation's q over the earlier bodies' curves
    peers: list[np.ndarray] = []
    for g in range(5):
        mine = [b for b in bodies if b.generation == g]
        decide = _percentile(settings[(g, "body")], 1)
        for b in mine:
            d = decide(b.learning_curve, list(peers))
            assert (b.outcome == "stopped") == (d is not None), (g, b.idx)
            if d is not None:
                assert b.inner_evaluations == d
        peers += [b.learning_curve for b in mine if b.outcome != "failed"]


#: per body stopper under a risk budget: its config, and its rule at a setting of its knob
BODY_RULES: dict[str, tuple[dict[str, Any], Any]] = {
    "rungs": ({"type": "rungs", "risk": 0.5}, lambda eta: _rungs(eta=int(eta))),
    "no_gain": ({"type": "no_gain", "risk": 0.5},
                lambda ratio: (lambda c, p: _no_gain(c, p, ratio=ratio))),
    "gesp": ({"type": "gesp", "risk": 0.5}, None),
}


@pytest.mark.parametrize("name", sorted(BODY_RULES))
def test_each_body_stopper_under_a_risk_budget_follows_its_rule(tmp_path, name):
    cfg, rule = BODY_RULES[name]
    db, _ = run(tmp_path, name, **{"nested.body_stopper": cfg, "nested.audit": {"every": 1},
                                   "budget.generations": 5})
    with Store.open(db) as st:
        log, audits, bodies = st.risk_log(), st.audits(), st.bodies()
    ladder = LADDERS[name]
    assert {r.level for r in log} == {"body"} and {r.knob for r in log} == {ladder.knob}
    expected = [ladder.setting(i) for i in _rule(_flags(audits), ladder, 0.5, 5)]
    assert [r.setting for r in log] == expected
    assert any(b.outcome == "stopped" for b in bodies)
    if rule is None:
        return
    peers: list[np.ndarray] = []
    for g in range(5):
        mine = [b for b in bodies if b.generation == g]
        for b in mine:
            d = rule(expected[g])(b.learning_curve, list(peers))
            assert (b.outcome == "stopped") == (d is not None), (g, b.idx)
        peers += [b.learning_curve for b in mine if b.outcome != "failed"]


def test_serial_and_process_stores_are_identical_under_risk_budgets(tmp_path):
    _, raw = load_experiment(TWO_LEVEL, {**TINY, **RISKY})
    serial, _ = run(tmp_path, "serial", **RISKY)
    procs, _ = run(tmp_path, "procs", raw_from=raw, **RISKY,
                   **{"executor.type": "process", "executor.workers": 2})
    assert store_digest(serial) == store_digest(procs)


def _child(out: str, method: str, generation: int) -> None:
    """Run RISKY into ``out``, SIGKILLed right after ``Store.<method>`` wrote ``generation``."""
    real = getattr(Store, method)

    def write(self: Any, *args: Any, **kwargs: Any) -> None:
        real(self, *args, **kwargs)
        rows = args[0] if method != "write_generation" else None
        gen = args[0] if rows is None else rows[0]["generation"]
        if gen == generation:
            os.kill(os.getpid(), signal.SIGKILL)

    setattr(Store, method, write)
    cfg, raw = load_experiment(TWO_LEVEL, {**TINY, **RISKY})
    run_experiment(cfg, raw, out, progress=False)


@pytest.mark.parametrize("method", ["write_generation", "write_inner_audits"])
def test_killed_and_resumed_equals_the_uninterrupted_run(tmp_path, method):
    whole, _ = run(tmp_path, "whole", **RISKY)
    p = mp.get_context("fork").Process(target=_child, args=(str(tmp_path / "cut"), method, 2))
    p.start()
    p.join(300)
    assert p.exitcode == -signal.SIGKILL
    assert main(["resume", str(tmp_path / "cut"), "--quiet"]) == 0
    assert store_digest(tmp_path / "cut" / "run.db") == store_digest(whole)


# -- the config ---------------------------------------------------------------------------------
@pytest.mark.parametrize("over, needle", [
    ({"stopper": {"type": "gesp", "risk": 0}}, "stopper.risk: Input should be greater than 0"),
    ({"stopper": {"type": "gesp", "risk": 1}}, "stopper.risk: Input should be less than 1"),
    ({"stopper": {"type": "gesp", "risk": 0.05, "t_grace": 30}, "nested.inner_audit": {"every": 1}},
     "stopper: risk: a risk budget moves grace_fraction along its ladder (0.9, 0.75, 0.6, 0.5, "
     "0.4, 0.3, 0.2, 0.1, 0.05, 0.025, 0.01); give its start as grace_fraction, not t_grace"),
    ({"stopper": {"type": "gesp", "risk": 0.05, "grace_fraction": 0.15},
      "nested.inner_audit": {"every": 1}},
     "stopper: risk: grace_fraction = 0.15 is where the walk would start, and it must be one of "
     "its ladder's settings: 0.9, 0.75, 0.6, 0.5, 0.4, 0.3, 0.2, 0.1, 0.05, 0.025, 0.01"),
    ({"stopper": {"type": "gesp", "risk": 0.05}},
     "stopper: risk: a risk budget needs audits: add nested.inner_audit: {every: k}"),
    ({"nested.body_stopper": {"type": "percentile", "risk": 0.05}},
     "nested: body_stopper: risk: a risk budget needs audits: add nested.audit: {every: k}"),
    ({"nested.body_stopper": {"type": "rungs", "risk": 0.05, "eta": 5},
      "nested.audit": {"every": 1}},
     "nested.body_stopper: risk: eta = 5 is where the walk would start, and it must be one of "
     "its ladder's settings: 2, 3, 4, 6"),
    ({"nested.body_stopper": {"type": "percentile", "risk": 1.5}, "nested.audit": {"every": 1}},
     "nested.body_stopper.risk: Input should be less than 1"),
    ({"nested.body_stopper": {"type": "median", "risk": 0.05}, "nested.audit": {"every": 1}},
     "nested.body_stopper.risk: unknown field"),
    ({"nested.body_stopper": {"type": "any_of", "stoppers": [
        {"type": "no_gain", "risk": 0.1}, {"type": "rungs", "risk": 0.1}]},
      "nested.audit": {"every": 1}},
     "nested: body_stopper: risk: one risk budget per level: give risk to one stopper of the "
     "any_of"),
])
def test_a_bad_risk_budget_is_one_line_exit_2(tmp_path, over, needle):
    assert_run_refused(edited(TWO_LEVEL, over), tmp_path, needle)


def test_a_flat_run_has_no_audit_for_a_risk_budget(tmp_path):
    data = {"task": {"type": "gym", "env_id": "Pendulum-v1", "t_max": 50},
            "learner": {"type": "cmaes", "popsize": 4}, "budget": {"generations": 1},
            "stopper": {"type": "gesp", "risk": 0.05}}
    assert_run_refused(data, tmp_path, "stopper: risk: a risk budget needs audits, and only a "
                       "nested run audits its evaluations (nested.inner_audit)")


def test_the_docs_examples_of_the_audit_and_the_risk_budget_validate():
    import yaml

    from gesp_evo.experiment.config import validate_experiment
    from tests.doc_blocks import fenced_blocks

    page = (TWO_LEVEL.parents[2] / "docs" / "stopping.md").read_text(encoding="utf-8")
    blocks = [b for lang, b in fenced_blocks(page.split("## The inner audit")[1]) if lang == "yaml"]
    assert len(blocks) == 2

    def merged(base: dict[str, Any], over: dict[str, Any]) -> dict[str, Any]:
        """The block's sections over the config's; its ``nested`` keys over the config's."""
        nested = {**base["nested"], **over.get("nested", {})}
        return {**base, **over, "nested": nested}

    base = yaml.safe_load(TWO_LEVEL.read_text())
    for block in blocks:
        cfg = validate_experiment(merged(base, yaml.safe_load(block)), "docs/stopping.md")
        assert cfg.nested is not None and cfg.nested.inner_audit is not None


def test_gesp_evo_shadow_replays_a_body_stopper_under_a_risk_budget(tmp_path):
    """On a run without a body stopper every halted body's finished fitness is stored, so the
    replay audits each; its settings and halts follow the documented rule."""
    from gesp_evo.analysis import shadow_nested as N

    db, _ = run(tmp_path, "plain", **{"nested.body_stopper": None, "budget.generations": 5})
    stored = N.load_nested(db)
    cfg = {"type": "percentile", "risk": 0.5, "startup": 1}
    decisions = N.replay_bodies(stored, N.build_for(stored, cfg))
    flags = [(d.generation, d.full_fitness > d.best_known) for d in decisions
             if d.halted and d.best_known is not None]
    ladder = LADDERS["percentile"]
    qs = [ladder.setting(i) for i in _rule(flags, ladder, 0.5, 5)]
    assert len(set(qs)) >= 2, "the setting should have moved"
    peers: list[np.ndarray] = []
    for g in range(5):
        mine = [(b, d) for b, d in zip(stored.bodies, decisions, strict=True) if b.generation == g]
        decide = _percentile(qs[g], 1)
        for b, d in mine:
            assert d.halted_at == decide(b.curve, list(peers)), (g, b.idx)
        peers += [b.curve[: d.halted_at or len(b.curve)] for b, d in mine if b.outcome != "failed"]
    rows = N.analyse_nested([db], [cfg])
    assert rows[0].setting == "{type: percentile, risk: 0.5, startup: 1}"
    assert rows[0].halted == sum(d.halted for d in decisions) > 0


def test_a_flat_shadow_replay_refuses_a_risk_budget_in_one_line():
    from gesp_evo.analysis import shadow as S
    from gesp_evo.errors import ConfigError

    with pytest.raises(ConfigError, match=r"^stopper \{'type': 'gesp', 'risk': 0.05\}: risk: a "
                       r"risk budget moves its knob between a nested run's outer generations; "
                       r"replay one on a nested run with --body-stopper, or give the knob "
                       r"\(e.g. grace_fraction\) here$"):
        S.build({"type": "gesp", "risk": 0.05}, 10, "maximize")
