"""Problem-specific stoppers and composition: exact stop steps on hand-made curves."""

from __future__ import annotations

import numpy as np
import pytest

from gesp_evo.stopping import (
    GESP,
    AnyOf,
    NeverStop,
    NoProgress,
    ProgressRate,
    StopperError,
    Threshold,
)
from tests.stoppers_kit import Rec, complete, stop_step


def test_never_stop():
    assert stop_step(NeverStop(), [-1e9] * 100) is None


def test_wall_of_death_kills_a_motionless_robot_at_frame_125():
    # The wall's position is accumulated in float64: after 125 frames it is 5.0000000000000036,
    # just past a robot resting at x = 5.0 (the product 125 * 0.04 would be exactly 5.0).
    assert stop_step(ProgressRate(0.04), [5.0] * 4800) == 125


def test_progress_rate_exact_steps_and_offset():
    assert stop_step(ProgressRate(1.0, offset=0.5), [10.0] * 20) == 10  # 10 < 10.5
    assert stop_step(ProgressRate(1.0), [float(t) for t in range(1, 30)]) is None
    assert stop_step(ProgressRate(-1.0, offset=0.0, direction="minimize"), [-3.0] * 10) == 4
    s = ProgressRate(0.04)
    assert s.eligible_when_stopped


def test_progress_rate_restarts_each_evaluation():
    s = ProgressRate(0.04)
    assert stop_step(s, [5.0] * 200) == 125
    assert stop_step(s, [5.0] * 200) == 125


def test_no_progress_window():
    curve = [1.0, 2.0, 3.0] + [3.0] * 10
    # best set at t=3; t=3+4=7 is the 4th step without improvement
    assert stop_step(NoProgress(4), curve) == 7
    # improvements smaller than min_delta do not count
    creeping = [1.0 + 0.01 * t for t in range(20)]
    assert stop_step(NoProgress(3, min_delta=0.05), creeping) == 4
    assert stop_step(NoProgress(3), creeping) is None
    assert stop_step(NoProgress(2, direction="minimize"), [5.0, 4.0, 4.5, 4.2, 3.0]) == 4
    with pytest.raises(StopperError):
        NoProgress(0)


def test_threshold():
    assert stop_step(Threshold(0.0), [1.0, 0.5, -0.1, 2.0]) == 3
    assert stop_step(Threshold(0.0, after=3), [-1.0, -1.0, -1.0, -1.0]) == 4
    assert stop_step(Threshold(0.0, direction="minimize"), [-1.0, 0.5]) == 2


def test_any_of_reports_the_child_that_fired_and_its_eligibility():
    gesp = GESP(10, t_grace=2, rule="paper")
    complete(gesp, [float(t) for t in range(1, 11)])
    both = AnyOf(Threshold(-5.0), gesp)
    assert stop_step(both, [0.0] * 10) == 3
    assert both.fired() is gesp and not both.eligible_when_stopped
    assert stop_step(both, [-6.0] * 10) == 1
    assert both.fired().name == "threshold" and both.eligible_when_stopped
    assert both.name == "any(threshold,gesp)"


def test_any_of_forwards_end_so_gesp_learns_from_eligible_task_stops():
    gesp = GESP(10, t_grace=2, rule="paper")
    both = AnyOf(ProgressRate(0.5), gesp)
    curve = [1.0, 2.0, 3.0, 2.0]  # as if a task stopper ended it at t=4 (eligible)
    complete(both, curve, outcome="stopped", eligible=True)
    assert gesp.reference == curve + [2.0] * 6
    st = both.state_dict()
    other = AnyOf(ProgressRate(0.5), GESP(10, t_grace=2, rule="paper"))
    other.load_state_dict(st)
    assert other.stoppers[1].reference == gesp.reference


def test_any_of_validation():
    with pytest.raises(StopperError):
        AnyOf()
    with pytest.raises(StopperError, match="direction"):
        AnyOf(NeverStop(), NeverStop(direction="minimize"))


def test_frozen_any_of_does_not_learn():
    gesp = GESP(5, t_grace=1, rule="paper")
    frozen = AnyOf(gesp).frozen()
    frozen.end(Rec(3.0, 5, curve=np.ones(5) * 3))
    assert gesp.reference is None and frozen.stoppers[0].reference is None
