"""GESP on hand-made curves: the exact step of every stop, and the reference's life cycle."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from gesp_evo.stopping import GESP, StopperError
from gesp_evo.stopping import sign as direction_sign
from tests.stoppers_kit import Rec, complete, stop_step


def with_reference(curve, **kw) -> GESP:
    kw.setdefault("t_grace", 2)
    kw.setdefault("rule", "paper")
    g = GESP(len(curve) if "t_max" not in kw else kw.pop("t_max"), **kw)
    complete(g, curve)
    return g


RAMP = [float(t) for t in range(1, 11)]  # f[t] = t


def test_never_stops_without_reference():
    g = GESP(10, t_grace=2, rule="paper")
    assert stop_step(g, [-100.0] * 10) is None


@pytest.mark.parametrize("rule", ["paper", "simple"])
def test_flat_zero_against_ramp_stops_right_after_grace(rule):
    g = with_reference(RAMP, rule=rule)
    # t = 3 is the first step after the grace period: max(0, 0) < min(ref[3], ref[1]) = 1
    assert stop_step(g, [0.0] * 10) == 3


@pytest.mark.parametrize("rule", ["paper", "simple"])
@pytest.mark.parametrize("t_grace", [1, 2, 5, 9])
def test_never_stops_at_or_before_grace(rule, t_grace):
    g = with_reference(RAMP, rule=rule, t_grace=t_grace)
    assert stop_step(g, [-1e9] * 10) == t_grace + 1


@pytest.mark.parametrize("rule", ["paper", "simple"])
def test_monotone_lagging_candidate(rule):
    g = with_reference(RAMP, rule=rule)
    # behind by 1.5 < t_grace: never stopped; behind by 2.5 > t_grace: stopped at once
    assert stop_step(g, [t - 1.5 for t in RAMP]) is None
    assert stop_step(g, [t - 2.5 for t in RAMP]) == 3
    # exactly t_grace behind: f[t] = ref[t-g], the strict inequality does not fire
    assert stop_step(g, [t - 2.0 for t in RAMP]) is None


def test_paper_and_simple_differ_on_a_non_monotone_candidate():
    cand = [5.0, 5.0] + [0.5] * 8
    assert stop_step(with_reference(RAMP, rule="simple"), cand) == 3
    # paper: f[t-g] = 5 keeps it alive until t = 5, where max(0.5, 0.5) < min(5, 3)
    assert stop_step(with_reference(RAMP, rule="paper"), cand) == 5


def test_reevaluating_the_reference_is_never_stopped_by_the_paper_rule():
    zigzag = [0.0, 3.0, 1.0, 4.0, 2.0, 5.0, 0.0, 6.0, 1.0, 7.0]
    assert stop_step(with_reference(zigzag, rule="paper"), zigzag) is None
    # the simple rule stops the very same curve: f[7] = 0 < ref[5] = 2
    assert stop_step(with_reference(zigzag, rule="simple"), zigzag) == 7


def test_minimize_mirrors_maximize():
    g_max = with_reference(RAMP)
    g_min = with_reference([-x for x in RAMP], direction="minimize")
    for cand in ([0.0] * 10, [t - 2.5 for t in RAMP], [5.0, 5.0] + [0.5] * 8):
        assert stop_step(g_max, cand) == stop_step(g_min, [-x for x in cand])


def test_a_tie_never_replaces_the_reference():
    g = with_reference(RAMP)
    tie = [0.0] * 9 + [10.0]  # same final value, far worse on the way
    complete(g, tie)
    assert g.reference == RAMP
    better = [0.0] * 9 + [10.5]
    complete(g, better)
    assert g.reference == better


def test_a_stopped_evaluation_never_becomes_the_reference():
    g = with_reference(RAMP)
    complete(g, [100.0] * 5, outcome="stopped", eligible=False)
    assert g.reference == RAMP
    assert g.reference_final == 10.0


def test_failed_evaluations_are_ignored():
    g = with_reference(RAMP)
    complete(g, [100.0] * 10, outcome="failed", eligible=False)
    assert g.reference == RAMP


def test_without_modification_1_a_stopped_better_one_takes_over():
    g = with_reference(RAMP, require_eligible=False)
    complete(g, [100.0] * 5, outcome="stopped", eligible=False)
    assert g.reference == [100.0] * 10


def test_reference_that_ended_early_is_held_at_its_last_value():
    g = GESP(10, t_grace=2, rule="paper")
    complete(g, [1.0, 2.0, 3.0, 4.0], outcome="terminated")
    assert g.reference == [1.0, 2.0, 3.0, 4.0] + [4.0] * 6
    # 3.5 flat: survives while ref[t-2] <= 3.5, i.e. until min(ref[6], ref[4]) = 4 > 3.5
    assert stop_step(g, [3.5] * 10) == 6


def test_modification_2_makes_a_decreasing_objective_increasing():
    ref = [-float(t) for t in range(1, 11)]
    cand = [-2.0 * t for t in range(1, 11)]
    # without k: t=4 ties (max(-8,-4) = -4 = min(-4,-2)), t=5 fires
    assert stop_step(with_reference(ref), cand) == 5
    # with k = 2: ref' = t, cand' = 0, as in the flat-against-ramp case
    g = with_reference(ref, k=2.0)
    assert stop_step(g, cand) == 3
    assert g.reference == pytest.approx(ref)  # reported in the raw objective


def test_grace_fraction_and_validation():
    assert GESP(200, grace_fraction=0.2, rule="paper").t_grace == 40
    assert GESP(4800, t_grace=130, rule="paper").t_grace == 130
    for kwargs in ({"t_grace": 10}, {"t_grace": 11}, {"grace_fraction": 1.0},
                   {"t_grace": -1}, {"t_grace": 2, "grace_fraction": 0.1}):
        with pytest.raises(StopperError):
            GESP(10, **kwargs, rule="paper")
    with pytest.raises(StopperError, match="rule"):
        GESP(10, t_grace=2, rule="fancy")
    with pytest.raises(StopperError, match="direction"):
        GESP(10, t_grace=2, direction="up", rule="paper")


def test_the_defaults_are_the_simple_rule_and_a_fifth_of_t_max():
    g = GESP(4800)
    assert (g.rule, g.t_grace) == ("simple", 960)
    assert (GESP(10).t_grace, GESP(7).t_grace) == (2, 1)  # round(0.2 * 7) = 1
    # the simple rule stops a dip the paper's rule forgives: ref 1..10, candidate 0 0 5 ...
    paper = with_reference(RAMP, t_grace=2, rule="paper")
    simple = GESP(10, t_grace=2)
    complete(simple, RAMP)
    dip = [1.0, 2.0, 3.0, 0.5, 5.0, 6.0, 7.0, 8.0, 9.0, 10.0]
    assert (stop_step(paper, dip), stop_step(simple, dip)) == (None, 4)


def test_end_needs_the_curve():
    g = GESP(10, t_grace=2, rule="paper")
    with pytest.raises(StopperError, match="curve"):
        g.end(Rec(1.0, 10, curve=None))


def test_state_dict_round_trip_gives_the_same_decisions():
    g = with_reference([0.0, 3.0, 1.0, 4.0, 2.0, 5.0, 0.0, 6.0, 1.0, 7.0], k=0.5)
    h = GESP(10, t_grace=2, k=0.5, rule="paper")
    h.load_state_dict(g.state_dict())
    rng = np.random.default_rng(0)
    for _ in range(50):
        cand = rng.normal(2, 3, size=10)
        assert stop_step(g, cand) == stop_step(h, cand)
    with pytest.raises(StopperError, match="t_grace"):
        GESP(10, t_grace=3, rule="paper").load_state_dict(g.state_dict())


def test_state_dict_round_trip_is_exact_through_json_with_modification_2():
    """A resumed run must continue bit for bit: the shifted reference survives JSON exactly."""
    import json

    rng = np.random.default_rng(1)
    curve = np.cumsum(rng.normal(0.1, 0.3, 50))
    g = with_reference(list(curve), t_grace=5, k=0.1, direction="minimize")
    h = GESP(50, t_grace=5, k=0.1, direction="minimize", rule="paper")
    h.load_state_dict(json.loads(json.dumps(g.state_dict())))
    assert h._ref == g._ref and h._ref_final == g._ref_final
    assert stop_step(h, curve) is None  # the reference itself, re-run after a resume


def test_frozen_copy_reports_but_never_learns():
    g = with_reference(RAMP)
    f = g.frozen()
    assert stop_step(f, [0.0] * 10) == 3
    complete(f, [20.0] * 10)
    assert f.reference == RAMP and g.reference == RAMP


# -- properties against an independent, literal implementation of the rule ---------------------
def oracle(ref_curve, cand, g, rule, sign=1.0):
    """Stop step straight from the formulas, with the reference held past its end."""
    t_max = len(cand)
    ref = [sign * ref_curve[min(t, len(ref_curve)) - 1] for t in range(1, t_max + 1)]
    f = [sign * x for x in cand]
    for t in range(g + 1, t_max + 1):
        i, j = t - 1, t - g - 1
        if rule == "paper" and max(f[i], f[j]) < min(ref[i], ref[j]):
            return t
        if rule == "simple" and f[i] < ref[j]:
            return t
    return None


curves = st.lists(st.floats(-100, 100, allow_nan=False, width=32), min_size=3, max_size=30)


@settings(max_examples=300, deadline=None)
@given(ref=curves, cand=curves, data=st.data())
def test_matches_the_literal_rule(ref, cand, data):
    t_max = len(cand)
    ref = ref[:t_max]
    g = data.draw(st.integers(0, t_max - 1))
    rule = data.draw(st.sampled_from(["paper", "simple"]))
    direction = data.draw(st.sampled_from(["maximize", "minimize"]))
    sign = direction_sign(direction)
    stopper = GESP(t_max, t_grace=g, rule=rule, direction=direction)
    complete(stopper, ref, outcome="terminated" if len(ref) < t_max else "completed")
    got = stop_step(stopper, cand)
    assert got == oracle(ref, cand, g, rule, sign)
    assert got is None or got > g


@settings(max_examples=200, deadline=None)
@given(ref=curves, g=st.integers(0, 2))
def test_reference_replay_never_stopped_by_paper_rule(ref, g):
    stopper = GESP(len(ref), t_grace=g, rule="paper")
    complete(stopper, ref)
    assert stop_step(stopper, ref) is None


@settings(max_examples=200, deadline=None)
@given(a=curves, b=curves, g=st.integers(0, 2))
def test_rules_agree_on_monotone_curves(a, b, g):
    n = min(len(a), len(b))
    ref, cand = np.sort(np.asarray(a[:n])), np.sort(np.asarray(b[:n]))
    steps = []
    for rule in ("paper", "simple"):
        s = GESP(n, t_grace=g, rule=rule)
        complete(s, ref)
        steps.append(stop_step(s, cand))
    assert steps[0] == steps[1]


@settings(max_examples=100, deadline=None)
@given(ref=curves, cand=curves, g=st.integers(0, 2))
def test_maximize_minimize_symmetry(ref, cand, g):
    n = min(len(ref), len(cand))
    up = GESP(n, t_grace=g, rule="paper")
    down = GESP(n, t_grace=g, direction="minimize", rule="paper")
    complete(up, ref[:n])
    complete(down, [-x for x in ref[:n]])
    assert stop_step(up, cand[:n]) == stop_step(down, [-x for x in cand[:n]])
    assert math.isclose(up.reference_final, -down.reference_final)


def test_report_beyond_t_max_is_a_clear_error():
    g = with_reference(RAMP)
    g.begin()
    for t in range(1, 11):
        g.report(t, float(t))
    with pytest.raises(StopperError, match=r"t_max=10\) was asked about step t=11"):
        g.report(11, 11.0)
