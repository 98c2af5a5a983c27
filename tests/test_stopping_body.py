"""Body-level pruners (NoGain, Percentile/Median, Rungs): the exact step of every stop on
hand-made learning curves, their boundaries, frozen copies, checkpoints and composition."""

from __future__ import annotations

import json
import math
import pickle

import numpy as np
import pytest

import gesp_evo.stopping as stopping
from gesp_evo.stopping import (
    GESP,
    AnyOf,
    Median,
    NoGain,
    NoProgress,
    Percentile,
    Rungs,
    StopperError,
)
from gesp_evo.stopping.body import percentile_of_sorted
from tests.stoppers_kit import complete, stop_step

INF = math.inf


def fed(stopper, *curves):
    """The stopper after ``end`` has seen a completed body with each curve, in order."""
    for c in curves:
        complete(stopper, c)
    return stopper


def sparse_stop(stopper, reports) -> int | None:
    """Feed ``(t, f)`` reports that may skip values of t; the t of the stop (None: never)."""
    stopper.begin()
    for t, f in reports:
        if stopper.report(t, f):
            return t
    return None


# -- NoGain -----------------------------------------------------------------------------------

def test_no_gain_stops_at_the_first_t_with_no_gain_since_half_of_t():
    # t=2 compares with f(1) (gain), t=3 with f(round(1.5)) = f(2) = 2: no gain, stop
    assert stop_step(NoGain(), [1.0, 2.0, 2.0, 2.0]) == 3
    assert stop_step(NoGain(), [1.0, 2.0, 3.0, 4.0, 5.0]) is None
    # a flat curve: t=1 has no comparison point (round(0.5) = 0), t=2 compares with f(1)
    assert stop_step(NoGain(), [7.0] * 5) == 2


def test_no_gain_rounds_half_to_even():
    # t=5 compares with f(round(2.5)) = f(2) = 1 (gain); round-half-up would compare with
    # f(3) = 2 and stop at 5. t=6 compares with f(3) = 2: no gain.
    assert stop_step(NoGain(), [0.0, 1.0, 2.0, 2.0, 2.0, 2.0]) == 6
    assert stop_step(NoGain(), [0.0, 1.0, 2.0, 2.0, 2.0]) is None


def test_no_gain_grace_and_ratio_boundaries():
    assert stop_step(NoGain(grace=3), [7.0] * 10) == 4
    assert stop_step(NoGain(grace=0), [7.0] * 10) == 2
    # ratio 0.25: t=2 has round(0.5) = 0, so the first comparison is t=3 against f(1)
    assert stop_step(NoGain(ratio=0.25), [7.0] * 10) == 3
    # ratio 0.9: round(0.9 t) == t for t = 2, 3, 4 (not judged); t=5 compares with f(4)
    assert stop_step(NoGain(ratio=0.9), [7.0] * 10) == 5


def test_no_gain_minimise():
    assert stop_step(NoGain(direction="minimize"), [5.0, 4.0, 4.0, 4.0]) == 3
    assert stop_step(NoGain(direction="minimize"), [5.0, 4.0, 3.0, 2.0, 1.0]) is None
    assert stop_step(NoGain(), [5.0, 4.0, 3.0, 2.0, 1.0]) == 2  # falling: worse when maximising


def test_no_gain_holds_values_between_sparse_reports():
    s = NoGain()
    # t=40 compares with f(20), held from the report at t=10 (1.0): a gain
    assert sparse_stop(s, [(10, 1.0), (25, 2.0), (40, 2.0)]) is None
    # t=50 compares with f(25) = 2.0: no gain
    assert sparse_stop(s, [(10, 1.0), (25, 2.0), (40, 2.0), (50, 2.0)]) == 50
    # no report at or before round(0.5 * 30) = 15: not judged
    assert sparse_stop(s, [(20, 1.0), (30, 1.0)]) is None


def test_no_gain_is_per_body_and_eligible():
    s = NoGain()
    assert stop_step(s, [1.0, 2.0, 2.0]) == 3
    assert stop_step(s, [5.0, 6.0, 7.0]) is None  # begin() forgot the previous body
    complete(s, [1.0, 1.0])
    assert stop_step(s, [1.0, 1.0]) == 2  # end() learns nothing
    assert s.name == "no_gain" and s.eligible_when_stopped
    assert s.state_dict() == {}


# -- Percentile / Median ----------------------------------------------------------------------

RAMPS = ([1.0 * t for t in range(1, 6)], [2.0 * t for t in range(1, 6)],
         [3.0 * t for t in range(1, 6)])  # at every t the earlier values are t, 2t, 3t


def test_median_stops_below_the_median_of_earlier_bodies_at_t():
    m = fed(Median(startup=3), *RAMPS)
    assert m.bounds == [2.0, 4.0, 6.0, 8.0, 10.0]
    assert stop_step(m, [2.0, 4.0, 6.0, 7.9, 100.0]) == 4
    assert stop_step(m, [2.0, 4.0, 6.0, 8.0, 10.0]) is None  # ties go on
    assert m.name == "median" and not m.eligible_when_stopped


def test_percentile_q_interpolates_between_ranks():
    # q=25 of (t, 2t, 3t): position 0.5 between t and 2t, so the bound is 1.5 t
    p = fed(Percentile(25, startup=3), *RAMPS)
    assert p.bounds == [1.5, 3.0, 4.5, 6.0, 7.5]
    assert stop_step(p, [1.5, 3.0, 4.5, 6.0, 7.5]) is None
    assert stop_step(p, [1.5, 3.0, 4.49, 6.0, 7.5]) == 3
    # q=90: position 1.8, bound 2t + 0.8 t = 2.8 t
    p90 = fed(Percentile(90, startup=3), *RAMPS)
    assert p90.bounds == pytest.approx([2.8, 5.6, 8.4, 11.2, 14.0], abs=1e-12)
    assert stop_step(p90, [2.9, 5.7, 8.3, 20.0, 20.0]) == 3


def test_percentile_of_sorted_matches_numpy_linear():
    rng = np.random.default_rng(0)
    for n in (1, 2, 3, 7, 50):
        values = sorted(rng.normal(size=n).tolist())
        for q in (0.5, 10.0, 25.0, 50.0, 62.5, 99.9):
            assert percentile_of_sorted(values, q) == pytest.approx(
                float(np.percentile(values, q)), rel=1e-12, abs=1e-15)
    assert percentile_of_sorted([-INF, 5.0], 50.0) == -INF  # an infinite end wins
    assert percentile_of_sorted([-INF, -INF, 5.0], 50.0) == -INF
    assert percentile_of_sorted([1.0, INF], 50.0) == INF
    assert percentile_of_sorted([-INF, 5.0, 7.0], 50.0) == 5.0


def test_percentile_startup_counts_finished_bodies():
    p = Percentile(50, startup=2)
    complete(p, [10.0] * 5)
    assert stop_step(p, [0.0] * 5) is None  # one body finished: startup not reached
    complete(p, [10.0] * 5, outcome="failed")  # a failed body is not counted
    assert stop_step(p, [0.0] * 5) is None
    complete(p, [10.0] * 5, outcome="stopped", eligible=False)  # a stopped body is
    assert stop_step(p, [0.0] * 5) == 1
    assert stop_step(Percentile(50, startup=0), [0.0] * 5) is None  # nobody reached any t


def test_percentile_warmup_and_interval_boundaries():
    p = fed(Median(startup=1, warmup=2), [10.0] * 6)
    assert p.decision_points == [3, 4, 5, 6]
    assert stop_step(p, [0.0] * 6) == 3
    # warmup 1, interval 2: decisions at t = 3, 5 only
    q = fed(Median(startup=1, warmup=1, interval=2), [10.0] * 6)
    assert q.decision_points == [3, 5]
    assert stop_step(q, [0.0, 0.0, 10.0, 0.0, 10.0, 0.0]) is None  # bad only between decisions
    assert stop_step(q, [10.0, 10.0, 10.0, 0.0, 0.0, 0.0]) == 5
    assert stop_step(q, [10.0, 10.0, 9.0, 10.0, 10.0, 10.0]) == 3


def test_percentile_compares_only_with_bodies_that_reached_t():
    # the short body (halted at t=1) counts at t=1 only: median {10, 0} = 5 there, 10 after
    p = fed(Median(startup=1), [10.0, 10.0, 10.0])
    complete(p, [0.0], outcome="stopped", eligible=False)
    assert p.bounds == [5.0, 10.0, 10.0]
    assert stop_step(p, [6.0, 6.0, 6.0]) == 2
    # no earlier body reached t = 4, 5: no decision there
    assert stop_step(p, [10.0, 10.0, 10.0, -1e9, -1e9]) is None


def test_percentile_minimise_stops_the_worse_side():
    # minimising, q=25 stops the highest quarter: the bound is 2.5 t on (t, 2t, 3t)
    p = fed(Percentile(25, startup=3, direction="minimize"), *RAMPS)
    assert p.bounds == [2.5, 5.0, 7.5, 10.0, 12.5]
    assert stop_step(p, [2.5, 5.0, 7.5, 10.0, 12.5]) is None
    assert stop_step(p, [2.5, 5.0, 7.6, 0.0, 0.0]) == 3


def test_percentile_nan_and_infinite_values():
    p = fed(Median(startup=1), [math.nan, 4.0], [-INF, 6.0], [5.0, 8.0])
    assert p.bounds == [-INF, 6.0]  # t=1: NaN left out, median of (-inf, 5) is -inf
    assert stop_step(p, [-INF, 5.9]) == 2
    assert stop_step(p, [-INF, 6.0]) is None


def test_percentile_sparse_reports_hold_the_last_value():
    p = fed(Median(startup=1, interval=10), [1.0] * 30)
    assert p.decision_points == [10, 20, 30]
    # t=20 passed between the reports at 15 (0.0) and 25 (5.0): judged on 0.0
    assert sparse_stop(p, [(15, 1.0), (25, 5.0)]) is None
    assert sparse_stop(p, [(15, 0.0), (25, 5.0)]) == 25
    assert sparse_stop(p, [(10, 1.0), (20, 0.5)]) == 20  # a report at the point itself counts
    assert sparse_stop(p, [(40, -1.0), (50, -1.0)]) is None  # the point 10 had no value yet


# -- Rungs ------------------------------------------------------------------------------------

EIGHT = [float(t) for t in range(1, 9)]


def test_rungs_keep_the_top_of_earlier_bodies_at_each_rung():
    r = fed(Rungs(min_resource=1, eta=2), EIGHT)
    assert r.decision_points == [1, 2, 4, 8]
    assert r.bounds == [1.0, 2.0, 4.0, 8.0]  # one earlier body: it must be matched
    assert stop_step(r, [1.0, 2.0, 3.0, 3.9, 9.0, 9.0, 9.0, 9.0]) == 4
    assert stop_step(r, [1.0, 2.0, 0.0, 4.0, 0.0, 0.0, 0.0, 8.0]) is None  # between rungs
    assert stop_step(r, [1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0, 7.9]) == 8
    assert r.name == "rungs" and not r.eligible_when_stopped


def test_rungs_rank_counts_the_body_itself():
    # eta=2, m=3 earlier values (1, 2, 3): n=4, the body must be at least the 2nd best: 2
    r = fed(Rungs(eta=2), [1.0], [2.0], [3.0])
    assert r.bounds == [2.0]
    assert stop_step(r, [2.0]) is None
    assert stop_step(r, [1.99]) == 1
    # eta=3, m=2: n=3, top 1/3 is the best: 2; m=5: n=6, the 2nd best of (1..5): 4
    r3 = fed(Rungs(eta=3), [1.0], [2.0])
    assert r3.bounds == [2.0]
    fed(r3, [3.0], [4.0], [5.0])
    assert r3.bounds == [4.0]
    assert stop_step(r3, [3.99]) == 1
    assert stop_step(r3, [4.0]) is None
    # eta=2, m=1: n=2, 2 // 2 = 1: the best of the two
    assert fed(Rungs(eta=2), [5.0]).bounds == [5.0]


def test_rungs_min_resource_startup_and_minimise():
    r = fed(Rungs(min_resource=3, eta=2), [5.0] * 12)
    assert r.decision_points == [3, 6, 12]
    assert stop_step(r, [0.0, 0.0, 5.0, 0.0, 0.0, 4.9] + [9.0] * 6) == 6
    assert stop_step(r, [0.0] * 12) == 3
    late = fed(Rungs(eta=2, startup=2), [5.0])
    assert stop_step(late, [0.0]) is None
    complete(late, [5.0])
    assert stop_step(late, [0.0]) == 1
    lo = fed(Rungs(eta=2, direction="minimize"), [1.0, 1.0], [3.0, 3.0], [2.0, 2.0])
    assert lo.bounds == [2.0, 2.0]
    assert stop_step(lo, [2.0, 2.01]) == 2
    assert stop_step(lo, [2.0, 2.0]) is None


def test_rungs_sparse_reports_judge_a_skipped_rung_on_the_held_value():
    r = fed(Rungs(eta=2), EIGHT)
    assert sparse_stop(r, [(1, 1.0), (3, 3.0)]) == 3  # rung 2 held f(1) = 1.0 < 2
    assert sparse_stop(r, [(2, 2.0), (3, 3.0), (5, 4.0)]) == 5  # rung 4 held f(3) = 3.0 < 4
    # rung 1 had no value yet (not judged); rungs 2, 4, 8 reported exactly
    assert sparse_stop(r, [(2, 2.0), (4, 4.0), (8, 8.0), (9, 0.0)]) is None
    assert sparse_stop(r, [(20, 0.0)]) is None  # no value was held at rung 1


def test_rungs_records_halted_bodies_at_the_rungs_they_reached():
    r = fed(Rungs(eta=2), EIGHT)
    complete(r, [1.0, 2.0, 3.0, 3.0], outcome="stopped", eligible=False)
    assert r.bounds == [1.0, 2.0, 4.0, 8.0]  # m=2 at rungs 1, 2, 4: n=3, the best
    fed(r, [1.0, 3.0], [1.0, 3.0])
    assert r.bounds == [1.0, 3.0, 4.0, 8.0]  # rung 2 holds 2, 3, 3, 3: the 2nd best is 3


# -- common machinery -------------------------------------------------------------------------

@pytest.mark.parametrize("make", [lambda: Median(startup=1), lambda: Rungs(eta=2)])
def test_frozen_copies_do_not_see_later_ends(make):
    s = fed(make(), [1.0] * 4)
    view = s.frozen()
    assert stop_step(view, [1.0] * 4) is None
    complete(s, [10.0] * 4)
    complete(s, [10.0] * 4)
    complete(view, [100.0] * 4)  # a frozen copy's end changes nothing
    assert stop_step(view, [1.0] * 4) is None
    assert stop_step(s.frozen(), [1.0] * 4) == 1
    assert stop_step(s, [1.0] * 4) == 1
    assert view.bounds == [1.0] * len(view.bounds)


def test_a_frozen_copy_carries_no_history():
    p = Median(startup=1)
    sizes = []
    for k in range(40):
        complete(p, [float(k)] * 50)
        sizes.append(len(pickle.dumps(p.frozen())))
    assert sizes[-1] == sizes[0]
    assert len(pickle.dumps(p)) > 10 * sizes[-1]
    with pytest.raises(StopperError, match="^a frozen median has no history to save$"):
        p.frozen().state_dict()


def test_report_never_changes_what_was_learned():
    for s in (fed(Median(startup=1), *RAMPS), fed(Rungs(eta=2), *RAMPS)):
        before = s.state_dict()
        stop_step(s, [-1.0] * 5)
        stop_step(s, [100.0] * 5)
        assert s.state_dict() == before


@pytest.mark.parametrize("make", [
    lambda: Percentile(30, startup=2, warmup=1, direction="minimize"),
    lambda: Rungs(min_resource=2, eta=2, startup=1),
])
def test_state_dict_round_trip_continues_identically(make):
    rng = np.random.default_rng(3)
    curves = [np.maximum.accumulate(rng.normal(size=int(rng.integers(1, 12)))).tolist()
              for _ in range(30)]
    curves[4] = [-INF, -INF, 1.0]  # infinities survive the trip as strings
    a = make()
    for c in curves[:15]:
        complete(a, c)
    text = json.dumps(a.state_dict(), allow_nan=False)
    b = make()
    b.load_state_dict(json.loads(text))
    assert b.bounds == a.bounds and b.state_dict() == a.state_dict()
    for c in curves[15:]:
        assert stop_step(a.frozen(), c) == stop_step(b.frozen(), c)
        complete(a, c)
        complete(b, c)
    assert b.state_dict() == a.state_dict()


def test_load_state_dict_refuses_other_parameters():
    state = fed(Median(startup=1), [1.0]).state_dict()
    with pytest.raises(StopperError, match=r"^checkpoint has q=50.0 but this percentile has 25.0$"):
        Percentile(25, startup=1).load_state_dict(state)
    with pytest.raises(StopperError,
                       match=r"^checkpoint has direction='maximize' but this median has "
                             r"'minimize'$"):
        Median(startup=1, direction="minimize").load_state_dict(state)
    with pytest.raises(StopperError, match=r"^checkpoint has eta=2 but this rungs has 3$"):
        Rungs(eta=3).load_state_dict(fed(Rungs(eta=2), [1.0]).state_dict())


def test_any_of_with_gesp():
    gesp = GESP(4, t_grace=1, rule="paper")
    both = AnyOf(gesp, Median(startup=1))
    complete(both, [1.0, 2.0, 3.0, 4.0])  # end reaches both: GESP's reference, the median's body
    assert gesp.reference == [1.0, 2.0, 3.0, 4.0]
    view = both.frozen()
    complete(both, [9.0, 9.0, 9.0, 9.0])
    # GESP (paper rule, g=1) first fires at t=2: max(f2, f1) < min(ref2, ref1) needs f < 1;
    # the median fires at t=1 below 1.0
    assert stop_step(view, [0.5, 0.5, 0.5, 0.5]) == 1
    assert view.fired().name == "median" and not view.eligible_when_stopped
    assert stop_step(view, [1.0, 2.0, 3.0, 4.0]) is None
    # the live one has seen the second body: median of (1, 9) at t=1 is 5
    assert stop_step(both.frozen(), [4.0, 9.0, 9.0, 9.0]) == 1
    gain = AnyOf(GESP(4, t_grace=1, rule="paper"), NoGain())
    assert stop_step(gain, [1.0, 1.0, 1.0, 1.0]) == 2
    assert gain.fired().name == "no_gain" and gain.eligible_when_stopped
    assert AnyOf(NoGain(), NoProgress(1), Rungs(eta=2)).name == "any(no_gain,no_progress,rungs)"


def test_exported():
    for name in ("NoGain", "Percentile", "Median", "Rungs"):
        assert name in stopping.__all__ and getattr(stopping, name).__module__ == (
            "gesp_evo.stopping.body")


@pytest.mark.parametrize("make, message", [
    (lambda: Percentile(0), "q must be in (0, 100), got 0"),
    (lambda: Percentile(100.0), "q must be in (0, 100), got 100.0"),
    (lambda: Percentile(-5), "q must be in (0, 100), got -5"),
    (lambda: Percentile("half"), "q must be in (0, 100), got 'half'"),
    (lambda: Percentile(50, startup=-1), "startup must be an integer >= 0, got -1"),
    (lambda: Percentile(50, warmup=-2), "warmup must be an integer >= 0, got -2"),
    (lambda: Percentile(50, interval=0), "interval must be a positive integer, got 0"),
    (lambda: Median(startup=1.5), "startup must be an integer >= 0, got 1.5"),
    (lambda: Rungs(eta=1), "eta must be an integer >= 2, got 1"),
    (lambda: Rungs(eta=2.5), "eta must be an integer >= 2, got 2.5"),
    (lambda: Rungs(min_resource=0), "min_resource must be a positive integer, got 0"),
    (lambda: Rungs(startup=-1), "startup must be an integer >= 0, got -1"),
    (lambda: NoGain(ratio=1.0), "ratio must be in (0, 1), got 1.0"),
    (lambda: NoGain(ratio=0), "ratio must be in (0, 1), got 0"),
    (lambda: NoGain(grace=-1), "grace must be an integer >= 0, got -1"),
    (lambda: NoGain(grace=True), "grace must be an integer >= 0, got True"),
    (lambda: NoGain(direction="up"), "direction must be 'maximize' or 'minimize', got 'up'"),
])
def test_bad_parameters_are_one_line_errors(make, message):
    with pytest.raises(StopperError) as err:
        make()
    assert str(err.value) == message


def test_end_needs_the_curve():
    class NoCurve:
        fitness, steps, outcome, eligible, curve = 1.0, 1, "completed", True, None

    with pytest.raises(StopperError, match="^rungs needs the learning curve of each body"):
        Rungs().end(NoCurve())


def test_no_gain_refuses_a_step_that_does_not_advance():
    s = NoGain()
    s.begin()
    s.report(1, 1.0)
    s.report(2, 1.5)
    with pytest.raises(StopperError) as err:
        s.report(2, 1.5)
    assert str(err.value) == "no_gain was told t=2 after t=2: t must increase"


def test_reprs_name_every_parameter():
    assert repr(NoGain()) == "NoGain(ratio=0.5, grace=0, direction='maximize')"
    assert repr(Percentile(25, direction="minimize")) == (
        "Percentile(q=25.0, startup=5, warmup=0, interval=1, direction='minimize')")
    assert repr(Median(startup=2)) == (
        "Median(startup=2, warmup=0, interval=1, direction='maximize')")
    assert repr(Rungs()) == "Rungs(min_resource=1, eta=3, startup=0, direction='maximize')"
