"""The rollout loop: run one policy in one environment under one stopper, and record it.

``rollout`` is the only place the project steps a simulator on behalf of a learner, so every
compute figure (``Evaluation.steps``) comes from here and counts exactly the ``env.step`` calls made.

Chunks: an open-loop body in an environment with ``run_frames`` (the 2D world's compiled loop)
runs its frames after the first in chunks, the stopper still asked after every frame with the
objective ``step`` would have given: the same evaluation, bit for bit, with less Python per
frame. A stop inside a chunk leaves the frames after it simulated but never counted. The
per-step loop of ``rollout`` stays one function: it is the hot loop of every evaluation.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import gymnasium as gym
import numpy as np

from gesp_evo.stopping import (
    COMPLETED,
    FAILED,
    STOPPED,
    TERMINATED,
    NeverStop,
    Outcome,
    Stopper,
    StopperError,
    sign,
)

Policy = Callable[[Any], Any]


@dataclass
class Evaluation:
    """The record of one evaluation (see docs/stopping.md, "Evaluation records").

    Attributes:
        fitness: the objective at the last simulated step (``f[steps]``); ``-inf`` (``+inf`` when
            minimising) if the simulation failed.
        steps: control steps simulated; every budget and plot counts compute as their sum.
        outcome: ``completed`` (reached ``t_max``), ``terminated`` (the task ended it),
            ``stopped`` (a stopper ended it) or ``failed`` (NaN or an exception in the simulator).
        stopped_by: name of the stopper that ended it, if any.
        eligible: whether this solution may be reported as the best (Modification 1).
        curve: ``f[1..steps]`` as float64 (exactly the values the stopper saw, so a GESP
            reference built from it compares a re-run of the same solution as equal, never as
            a rounding error behind), or None when not kept. The store keeps curves as float32.
        descriptor: behaviour descriptor (``info["descriptor"]`` at the last step), if any.
        wall_seconds: wall time of the rollout.
        error: what went wrong, for ``failed`` evaluations.
    """

    fitness: float
    steps: int
    outcome: Outcome
    stopped_by: str | None = None
    eligible: bool = True
    curve: np.ndarray | None = None
    descriptor: np.ndarray | None = None
    wall_seconds: float = 0.0
    error: str | None = None
    extra: dict[str, Any] = field(default_factory=dict)

    @classmethod
    def failed(
        cls,
        error: str,
        direction: str = "maximize",
        *,
        steps: int = 0,
        curve: np.ndarray | None = None,
        wall_seconds: float = 0.0,
        extra: dict[str, Any] | None = None,
    ) -> Evaluation:
        """The record of an evaluation that broke (or could not start): the worst fitness for
        ``direction``, ineligible, ``error`` kept, so every consumer reads it like any other.

        Args:
            error: what went wrong, in one line.
            direction: ``"maximize"`` (the worst is ``-inf``) or ``"minimize"`` (``+inf``).
            steps: control steps simulated before it broke.
            curve: the objective values seen until then (or an empty array, or None when the
                caller keeps no curves).
            wall_seconds: wall time spent.
            extra: task-specific fields its successful records carry too.

        Returns:
            An ``Evaluation`` with ``outcome == "failed"``.
        """
        worst = -sign(direction) * math.inf
        return cls(worst, steps, FAILED, eligible=False, curve=curve, wall_seconds=wall_seconds,
                   error=error, extra={} if extra is None else extra)


def null_action(space: gym.Space[Any]) -> Any:
    """A fixed, valid action for environments whose control is built into the body (open loop)."""
    if isinstance(space, gym.spaces.Box):
        return np.clip(np.zeros(space.shape, dtype=space.dtype), space.low, space.high)
    if isinstance(space, gym.spaces.Discrete):
        return space.start
    if isinstance(space, gym.spaces.MultiBinary | gym.spaces.MultiDiscrete):
        return np.zeros(space.shape, dtype=space.dtype)
    raise TypeError(f"no null action for action space {space!r}; pass a policy")


def _finite_obs(obs: Any) -> bool:
    if isinstance(obs, np.ndarray):
        return bool(np.isfinite(obs).all()) if obs.dtype.kind == "f" else True
    if isinstance(obs, float):
        return math.isfinite(obs)
    return True


#: Wrappers that do nothing per step once the first step has passed them (gymnasium's
#: defaults from ``gym.make``): frames may run past them in chunks.
_PASSIVE_WRAPPERS: tuple[type, ...] = (
    gym.wrappers.OrderEnforcing,
    gym.wrappers.PassiveEnvChecker,
)


def _frame_runner(
    env: gym.Env,
) -> Callable[[int, bool], tuple[list[float], int] | None] | None:
    """The environment's ``run_frames`` when only passive wrappers stand between it and the
    caller, else None (another wrapper may change every step, so it must see every step)."""
    inner: Any = env
    while isinstance(inner, gym.Wrapper):
        if type(inner) not in _PASSIVE_WRAPPERS:  # a subclass may act on every step
            return None
        inner = inner.env
    return getattr(inner, "run_frames", None)


def _hand_over(
    ran: tuple[list[float], int],
    t: int,
    t_max: int,
    env_t_max: int,
    keep: Callable[[float], None],
    report: Callable[[int, float, dict[str, Any]], bool],
) -> tuple[int, int, Outcome | None]:
    """Give a chunk of frames (``run_frames``' objectives and how the last ended) to the record
    and the stopper, frame by frame, as ``rollout``'s step loop would: (the last step handed
    over, the last step the stopper was asked about, None to go on or how it ended)."""
    fs, end = ran
    last = len(fs) - 1
    asked = t
    for k, f in enumerate(fs):
        t += 1
        if f != f:
            return t, asked, FAILED
        keep(f)
        terminated = end == 2 and k == last
        if terminated or t >= env_t_max:  # the task's end (the env's own t_max truncates)
            return t, t - 1, TERMINATED if t < t_max or terminated else COMPLETED
        asked = t
        if report(t, f, {"objective": f}):
            return t, asked, STOPPED
    return t, asked, None


def rollout(
    env: gym.Env,
    policy: Policy | None,
    stopper: Stopper | None,
    t_max: int,
    *,
    seed: int | None = None,
    keep_curve: bool = True,
    check_obs: bool = True,
    trace: bool = False,
) -> Evaluation:
    """Run one evaluation of at most ``t_max`` control steps.

    The objective ``f[t]`` is ``info["objective"]`` when the environment provides it, otherwise
    the cumulative reward. After each step the task's own end (``terminated``, or the env's
    ``truncated``) is honoured first; otherwise the stopper is asked. A stop on the last step
    still counts as ``stopped`` (as in the paper's Algorithm 1, it does not update GESP's
    reference). A NaN objective or observation, or an exception raised by the environment, ends
    the evaluation as ``failed`` with the worst fitness; it never raises for a broken
    simulation. A :class:`StopperError` (a stopper used outside its contract, e.g. a GESP with a
    shorter ``t_max`` than the rollout) is the caller's bug and propagates.

    ``policy`` maps an observation to an action and may have a ``reset()`` method (called once
    before the first step); ``None`` sends a fixed null action (open-loop bodies).
    ``stopper.end`` is *not* called here: the caller does it, in submission order.

    ``trace`` keeps what a record needs to be cut at an earlier step (speculative parallel
    GESP, ``gesp_evo.experiment.speculative``): ``extra["asked"]``, the steps at which the
    stopper was asked, and ``extra["descriptors"]``, the behaviour descriptor after every step
    when the environment reports one.

    Chunks: see the module docstring.
    """
    if t_max < 1:
        raise ValueError(f"t_max must be >= 1, got {t_max}")
    stopper = stopper if stopper is not None else NeverStop()
    start = time.perf_counter()
    values: list[float] = []  # f[1..t]; a list append is the cheapest per-step record
    keep = values.append
    t = 0
    asked = 0
    f = math.nan

    def failed(error: str) -> Evaluation:
        return Evaluation.failed(
            error, stopper.direction, steps=t,
            curve=np.asarray(values, dtype=np.float64) if keep_curve else None,
            wall_seconds=time.perf_counter() - start,
            extra={"asked": len(values)} if trace else {})

    try:
        obs, info = env.reset(seed=seed)
        act = _actor(env, policy)
        # only floating-point observations can be NaN: decide once, not every step
        check = check_obs and (isinstance(obs, float) or (
            isinstance(obs, np.ndarray) and obs.dtype.kind == "f"))
        descriptors: list[np.ndarray] | None = (
            [] if trace and "descriptor" in (info if isinstance(info, dict) else {}) else None)
        stopper.begin()
        report = stopper.report
        step = env.step
        cum = 0.0
        outcome: Outcome = COMPLETED
        frames = _frame_runner(env) if policy is None and not trace else None
        env_t_max = getattr(env.unwrapped, "t_max", t_max) if frames is not None else t_max
        stoppable = not isinstance(stopper, NeverStop)
        while t < t_max:
            if frames is not None and t >= 1:
                # a chunk never runs past the env's own t_max, where step() would truncate
                ran = frames(min(t_max - t, max(env_t_max - t, 1)), stoppable)
                if ran is not None:
                    t, asked, ended = _hand_over(ran, t, t_max, env_t_max, keep, report)
                    f = values[-1]  # (a NaN frame is not kept: failed() below)
                    info = {"objective": f}
                    if ended == FAILED:
                        return failed(f"non-finite objective at step {t}")
                    if ended is not None:
                        outcome = ended
                        break
                    continue
                frames = None  # the env declined: frame by frame from here
            t += 1
            obs, reward, terminated, truncated, info = step(act(obs))
            cum += float(reward)
            f = info.get("objective", cum)
            if f != f or (check and not _finite_obs(obs)):
                return failed(f"non-finite {'objective' if f != f else 'observation'} at step {t}")
            keep(f)
            if descriptors is not None:
                descriptors.append(np.asarray(info.get("descriptor"), dtype=np.float32))
            if terminated or truncated:
                outcome = TERMINATED if t < t_max or terminated else COMPLETED
                asked = t - 1
                break
            asked = t
            if report(t, f, info):
                outcome = STOPPED
                break
    except StopperError:  # a misconfigured stopper is the caller's bug, not a broken simulation
        raise
    except Exception as exc:  # a broken simulation is a result, not a crash
        return failed(f"{type(exc).__name__}: {exc}")
    return _record(stopper, outcome, f, t, values if keep_curve else None, info, start,
                   {"asked": asked, "descriptors": descriptors} if trace else {})


def _actor(env: gym.Env, policy: Policy | None) -> Policy:
    """What sends the actions: the policy (its ``reset`` called once), or the fixed null action
    of an open-loop body."""
    if policy is None:
        const = null_action(env.action_space)

        def act(_obs: Any) -> Any:
            return const

        return act
    reset = getattr(policy, "reset", None)
    if reset is not None:
        reset()
    return policy


def _record(stopper: Stopper, outcome: Outcome, f: float, t: int, values: list[float] | None,
            info: Any, start: float, extra: dict[str, Any]) -> Evaluation:
    """The record of a rollout that ended as ``outcome`` after ``t`` steps (not failed)."""
    stopped_by = None
    eligible = True
    if outcome == STOPPED:
        fired = stopper.fired()
        stopped_by = fired.name
        eligible = bool(fired.eligible_when_stopped)
    descriptor = info.get("descriptor") if isinstance(info, dict) else None
    return Evaluation(
        fitness=float(f),
        steps=t,
        outcome=outcome,
        stopped_by=stopped_by,
        eligible=eligible,
        curve=np.asarray(values, dtype=np.float64) if values is not None else None,
        descriptor=None if descriptor is None else np.asarray(descriptor, dtype=np.float32),
        wall_seconds=time.perf_counter() - start,
        extra=extra,
    )
