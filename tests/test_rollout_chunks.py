"""The 2D world's open-loop frames in chunks (``Modular2DEnv.run_frames``) give the evaluation
frame-by-frame stepping gives, bit for bit: curve, steps, outcome, fitness, who stopped it,
and the stopper's state afterwards, for every kind of end (completed, truncated by the env,
killed, stopped by a stopper inside a chunk)."""

from __future__ import annotations

import csv
import math
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest

import gesp_evo  # noqa: F401  (registers the envs)
from gesp_evo.encodings import reference_initial_population
from gesp_evo.environments.modular2d.env import COMPILED_LOOP, Modular2DEnv
from gesp_evo.evaluation import _frame_runner, rollout
from gesp_evo.stopping import GESP, NeverStop, ProgressRate, Threshold

pytestmark = pytest.mark.skipif(not COMPILED_LOOP, reason="the compiled servo loop is not built")

DATA = Path(__file__).parent / "data" / "reference_initpop_seeds4-33.csv"


def _robots() -> dict[str, tuple[int, int]]:
    """(seed, idx) of reference robots: one module, a few, many, and one the kill ends."""
    rows = list(csv.DictReader(DATA.open()))
    def first(pred) -> tuple[int, int]:
        r = next(r for r in rows if pred(r))
        return int(r["seed"]), int(r["idx"])
    return {
        "one": first(lambda r: int(r["n_bodies"]) == 1),
        "few": first(lambda r: 3 <= int(r["n_bodies"]) <= 5 and int(r["steps"]) == 4800),
        "many": first(lambda r: int(r["n_bodies"]) >= 25 and int(r["steps"]) == 4800),
        # 28 modules that crawl off the start in both worlds (the original's at frame 228)
        "killed": (11, 2),
    }


ROBOTS = _robots()


def _env(name: str, mode: str = "train", t_max: int = 4800) -> gym.Env:
    seed, idx = ROBOTS[name]
    body = reference_initial_population(seed, idx + 1)[idx].decode()
    return gym.make("gesp_evo/Modular2D-v0", body=body, terrain="rough_seed4", mode=mode,
                    t_max=t_max)


def _same(a, b) -> None:
    assert (a.outcome, a.steps, a.stopped_by, a.eligible) == (b.outcome, b.steps, b.stopped_by,
                                                             b.eligible)
    assert a.fitness == b.fitness or (math.isnan(a.fitness) and math.isnan(b.fitness))
    assert np.array_equal(a.curve, b.curve)


def _both(make, stopper_factory, t_max: int, monkeypatch):
    """The same evaluations chunked and frame by frame (a fresh stopper for each pass)."""
    out = []
    for chunks in (True, False):
        monkeypatch.setattr(Modular2DEnv, "run_in_chunks", chunks)
        stopper = stopper_factory()
        evs = []
        for name in make:
            ev = rollout(_env(name), None, stopper, t_max)
            if stopper is not None:
                stopper.end(ev)
            evs.append(ev)
        out.append((evs, stopper))
    return out


@pytest.mark.parametrize("name", ["one", "few", "many", "killed"])
def test_a_body_run_in_chunks_is_the_body_run_frame_by_frame(name, monkeypatch):
    calls = []
    step = Modular2DEnv.step
    monkeypatch.setattr(Modular2DEnv, "step", lambda self, a: calls.append(1) or step(self, a))
    (chunked, _), (stepped, _) = _both([name], NeverStop, 4800, monkeypatch)
    assert len(calls) == 1 + stepped[0].steps  # chunked: only the first frame went by step()
    _same(chunked[0], stepped[0])
    if name == "killed":
        assert chunked[0].outcome == "terminated" and chunked[0].steps < 1500
    else:
        assert chunked[0].outcome == "completed" and chunked[0].steps == 4800


def test_stoppers_stop_inside_a_chunk_at_the_same_step(monkeypatch):
    names = ["few", "many", "killed", "few", "one", "many"]
    (c, c_stop), (s, s_stop) = _both(names, lambda: GESP(t_max=2400, t_grace=130, rule="paper"), 2400,
                                     monkeypatch)
    for a, b in zip(c, s, strict=True):
        _same(a, b)
    assert c_stop.reference == s_stop.reference
    assert any(ev.outcome == "stopped" for ev in c)
    (c, _), (s, _) = _both(names, lambda: ProgressRate(0.04), 2400, monkeypatch)
    for a, b in zip(c, s, strict=True):
        _same(a, b)
    assert any(ev.outcome == "stopped" for ev in c)


@pytest.mark.parametrize("name", ["one", "few"])
def test_a_stop_inside_a_chunk_counts_its_own_step_and_wastes_less_than_a_chunk(name, monkeypatch):
    """Threshold(after=36) stops at step 37, inside a chunk: the evaluation is the one frame by
    frame gives, and the frames simulated past the stop stay below one chunk."""
    got = []
    for chunks in (True, False):
        monkeypatch.setattr(Modular2DEnv, "run_in_chunks", chunks)
        env = _env(name)
        got.append((rollout(env, None, Threshold(1e9, after=36), 4800), env.unwrapped))
    (a, env_a), (b, env_b) = got
    _same(a, b)
    assert (a.outcome, a.steps) == ("stopped", 37) and env_b.frame == 37
    chunk = Modular2DEnv.CHUNK_MODULE_FRAMES // env_a.body_counts()["n_bodies"]
    assert 37 <= env_a.frame < 37 + chunk
    assert env_a.frame > 37 or chunk == 1


def test_the_envs_own_t_max_truncates_as_frame_by_frame(monkeypatch):
    evs = []
    for chunks in (True, False):
        monkeypatch.setattr(Modular2DEnv, "run_in_chunks", chunks)
        evs.append(rollout(_env("few", t_max=700), None, NeverStop(), 1000))
    _same(*evs)
    assert (evs[0].outcome, evs[0].steps) == ("terminated", 700)


def test_chunks_only_past_passive_wrappers_and_for_open_loop_bodies():
    env = _env("few")
    assert _frame_runner(env) is not None
    assert _frame_runner(gym.wrappers.TimeLimit(env, 100)) is None

    class Counting(gym.wrappers.OrderEnforcing):  # a subclass may act on every step
        pass

    assert _frame_runner(Counting(env)) is None
    closed = Modular2DEnv(reference_initial_population(4, 1)[0].decode(), control="closed_loop")
    closed.reset()
    closed.step(closed.action_space.sample() * 0)
    assert closed.run_frames(10) is None
    fresh = Modular2DEnv(reference_initial_population(4, 1)[0].decode())
    fresh.reset()
    assert fresh.run_frames(10) is None  # the first frame goes through step()
