"""NoMovement (M-NIPES' rule): exact stop steps on hand-made info sequences, and in the env."""

from __future__ import annotations

import numpy as np
import pytest

from gesp_evo.environments.arena.env import ExploreArenaEnv
from gesp_evo.evaluation import rollout
from gesp_evo.stopping import NoMovement, StopperError


def stop_step(stopper: NoMovement, displacements: list[float], key: str = "displacement"
              ) -> int | None:
    stopper.begin()
    for t, d in enumerate(displacements, start=1):
        if stopper.report(t, 0.1, {key: d}):
            return t
    return None


def moves_at(steps: set[int], n: int = 300, d: float = 0.01) -> list[float]:
    return [d if t in steps else 0.0 for t in range(1, n + 1)]


def test_still_robot_stops_right_after_grace():
    assert stop_step(NoMovement(), [0.0] * 300) == 101


def test_ten_moves_stop_eleven_do_not():
    s = NoMovement()
    assert stop_step(s, moves_at(set(range(1, 11)))) == 101
    assert stop_step(s, moves_at(set(range(1, 12)))) is None
    assert stop_step(s, moves_at(set(range(90, 101)))) is None  # 11 moves, late ones too
    # moves after the grace period come too late to save it
    assert stop_step(s, moves_at({1, 2, 3} | set(range(101, 200)))) == 101


def test_threshold_is_strict():
    s = NoMovement(max_moving_steps=0)
    assert stop_step(s, [0.001] * 150) == 101            # exactly 1 mm is not a move
    assert stop_step(s, [0.0010001] + [0.0] * 149) is None


def test_boolean_key_and_missing_key():
    s = NoMovement(after=5, max_moving_steps=1, key="moved")
    s.begin()
    seq = [True, True, False, False, False, False]
    assert [s.report(t, 0.0, {"moved": m}) for t, m in enumerate(seq, 1)] == [False] * 6
    s.begin()
    assert [s.report(t, 0.0, {}) for t in range(1, 8)] == [False] * 5 + [True, True]
    s.begin()
    assert s.report(6, 0.0, None) is True


def test_sliding_window():
    s = NoMovement(after=10, max_moving_steps=1, window=5)
    # moving in steps 1..12, then still: the last-5 count falls to 1 at step 16
    assert stop_step(s, moves_at(set(range(1, 13)), n=40)) == 16


def test_begin_resets_and_contract():
    s = NoMovement(after=3, max_moving_steps=0)
    assert stop_step(s, [1.0] * 10) is None
    assert stop_step(s, [0.0] * 10) == 4
    assert s.eligible_when_stopped is True and s.name == "no_movement"
    assert s.state_dict() == {}


@pytest.mark.parametrize("kw", [{"after": -1}, {"max_moving_steps": 1.5}, {"window": 0},
                                {"min_displacement": -1.0}, {"min_displacement": "x"}])
def test_bad_parameters(kw):
    with pytest.raises(StopperError):
        NoMovement(**kw)


def test_in_env_a_still_robot_is_stopped_at_step_101():
    env = ExploreArenaEnv("obstacles", t_max=12.0)
    try:
        ev = rollout(env, lambda obs: np.zeros(4, dtype=np.float32), NoMovement(), env.max_steps)
        assert (ev.outcome, ev.steps, ev.stopped_by, ev.eligible) == (
            "stopped", 101, "no_movement", True)
        ev = rollout(env, lambda obs: np.ones(4, dtype=np.float32), NoMovement(), env.max_steps)
        assert ev.outcome == "completed" and ev.steps == 120
    finally:
        env.close()


def test_from_seconds():
    assert NoMovement.from_seconds(0.1).after == 100
    assert NoMovement.from_seconds(0.05, 10.0, max_moving_steps=3).after == 200
    with pytest.raises(StopperError):
        NoMovement.from_seconds(0.0)
