"""The rollout loop and the gymnasium wrapper: exact step counts and outcomes."""

from __future__ import annotations

import math

import gymnasium as gym
import numpy as np
import pytest

from gesp_evo.environments.wrappers import StopperWrapper
from gesp_evo.evaluation import rollout
from gesp_evo.stopping import GESP, NeverStop, StopperError, Threshold


class Scripted(gym.Env):
    """An env whose objective follows a given curve; may terminate, NaN or raise on cue."""

    observation_space = gym.spaces.Box(-np.inf, np.inf, (1,), np.float64)
    action_space = gym.spaces.Box(-1.0, 1.0, (1,), np.float32)

    def __init__(self, curve, terminate_at=None, nan_obs_at=None, raise_at=None, objective=True):
        self.curve = list(curve)
        self.terminate_at = terminate_at
        self.nan_obs_at = nan_obs_at
        self.raise_at = raise_at
        self.objective = objective
        self.t = 0

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        self.t = 0
        return np.zeros(1), {}

    def step(self, action):
        self.t += 1
        if self.t == self.raise_at:
            raise RuntimeError("simulator exploded")
        f = self.curve[self.t - 1]
        obs = np.array([np.nan if self.t == self.nan_obs_at else 0.0])
        info = {"objective": f} if self.objective else {}
        reward = f - (self.curve[self.t - 2] if self.t > 1 else 0.0)
        return obs, reward, self.t == self.terminate_at, False, info


def test_completed_counts_every_step():
    ev = rollout(Scripted(range(1, 11)), None, NeverStop(), 10)
    assert (ev.outcome, ev.steps, ev.fitness, ev.eligible) == ("completed", 10, 10.0, True)
    assert ev.curve.dtype == np.float64 and list(ev.curve) == list(range(1, 11))


@pytest.mark.parametrize("rule", ["paper", "simple"])
def test_a_rerun_of_the_reference_is_never_stopped_by_rounding(rule):
    """The reference is built from the rollout's curve: it must hold the exact values reported.

    0.1 and 2/3 are not float32 numbers (float32 rounds them up), so a float32 curve would put
    the reference a rounding error ahead of an identical re-run and stop it on the flat part.
    """
    curve = [0.1] * 20 + [2 / 3] * 20 + [2 / 3 + 0.3 * t for t in range(1, 21)]  # monotone
    gesp = GESP(t_max=60, t_grace=5, rule=rule)
    first = rollout(Scripted(curve), None, gesp, 60)
    gesp.end(first)
    assert gesp.reference == curve
    again = rollout(Scripted(curve), None, gesp, 60)
    assert (again.outcome, again.steps) == ("completed", 60)
    behind = rollout(Scripted([c - 1e-12 for c in curve]), None, gesp, 60)
    assert (behind.outcome, behind.steps) == ("stopped", 6)  # t_grace + 1: below by 1e-12


def test_terminated_by_the_task():
    ev = rollout(Scripted(range(1, 11), terminate_at=4), None, None, 10)
    assert (ev.outcome, ev.steps, ev.fitness, ev.eligible) == ("terminated", 4, 4.0, True)


def test_stopped_by_a_problem_specific_stopper_stays_eligible():
    ev = rollout(Scripted([3, 2, 1, 0, -1, -2]), None, Threshold(0.5), 6)
    assert (ev.outcome, ev.steps, ev.stopped_by, ev.eligible) == ("stopped", 4, "threshold", True)
    assert ev.fitness == 0.0


def test_stopped_by_gesp_is_not_eligible():
    g = GESP(10, t_grace=2, rule="paper")
    g.end(rollout(Scripted(range(1, 11)), None, g, 10))
    ev = rollout(Scripted([0.0] * 10), None, g, 10)
    assert (ev.outcome, ev.steps, ev.stopped_by, ev.eligible) == ("stopped", 3, "gesp", False)
    assert len(ev.curve) == 3


def test_cumulative_reward_is_the_default_objective():
    ev = rollout(Scripted([1.0, 3.0, 6.0], objective=False), None, None, 3)
    assert list(ev.curve) == [1.0, 3.0, 6.0]


@pytest.mark.parametrize("kw, error", [({"nan_obs_at": 3}, "observation"),
                                       ({"raise_at": 3}, "exploded")])
def test_broken_simulation_is_failed_not_raised(kw, error):
    ev = rollout(Scripted(range(1, 11), **kw), None, NeverStop(), 10)
    assert ev.outcome == "failed" and ev.steps == 3 and not ev.eligible
    assert ev.fitness == -math.inf and error in ev.error


def test_nan_objective_is_failed():
    ev = rollout(Scripted([1.0, float("nan"), 2.0]), None, None, 3)
    assert ev.outcome == "failed" and ev.steps == 2 and "objective" in ev.error
    ev = rollout(Scripted([1.0, float("nan")]), None, NeverStop(direction="minimize"), 2)
    assert ev.fitness == math.inf


def test_policy_reset_and_calls():
    calls = []

    class P:
        def reset(self):
            calls.append("reset")

        def __call__(self, obs):
            calls.append("act")
            return np.zeros(1, dtype=np.float32)

    rollout(Scripted(range(1, 4)), P(), None, 3)
    assert calls == ["reset", "act", "act", "act"]


def test_wrapper_truncates_and_teaches_gesp():
    g = GESP(10, t_grace=2, rule="paper")
    env = StopperWrapper(gym.wrappers.TimeLimit(Scripted(range(1, 11)), 10), g)
    env.reset()
    for _ in range(10):
        *_, term, trunc, info = env.step(np.zeros(1))
    assert g.reference == [float(t) for t in range(1, 11)]  # learned at the end of the episode
    env = StopperWrapper(gym.wrappers.TimeLimit(Scripted([0.0] * 10), 10), g)
    env.reset()
    for t in range(1, 11):  # noqa: B007  (t is read after the loop)
        _, _, term, trunc, info = env.step(np.zeros(1))
        if trunc:
            break
    assert t == 3 and info["stopped_by"] == "gesp" and not term
    assert env.last_episode.outcome == "stopped" and not env.last_episode.eligible


def test_wrapper_on_pendulum_learns_from_a_time_limited_episode():
    g = GESP(200, t_grace=40, rule="paper")
    env = StopperWrapper(gym.make("Pendulum-v1"), g)
    for episode in range(2):
        env.reset(seed=episode)
        for t in range(1, 201):  # noqa: B007
            *_, term, trunc, info = env.step(np.zeros(1, dtype=np.float32))
            if term or trunc:
                break
        if episode == 0:
            assert t == 200 and env.last_episode.outcome == "completed"
            assert g.reference_final == pytest.approx(env.last_episode.fitness)
    assert env.last_episode.steps == t


def test_a_stopper_shorter_than_the_rollout_is_an_error_not_a_failed_evaluation():
    with pytest.raises(StopperError, match="t_max"):
        rollout(Scripted(range(1, 21)), None, GESP(t_max=10, t_grace=2, rule="paper"), 20)
