"""Problems: what a candidate is for a task, and how one is evaluated.

A problem is built from the task's plain config (so a worker process can rebuild it from data),
keeps its simulator alive between evaluations, and turns one candidate into one ``Evaluation``
through ``rollout``. Problems are cached per process: an executor sends only the task config,
the candidate and the stopper, never a live simulator.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from typing import Any

import gymnasium as gym
import numpy as np

from gesp_evo.controllers.linear import MLPPolicy
from gesp_evo.evaluation import Evaluation, rollout
from gesp_evo.experiment.errors import UserError
from gesp_evo.stopping import Stopper


class Problem:
    """Base class. Subclasses set ``t_max`` and ``n_params`` (vector candidates) or
    ``genome_cls`` (genome candidates), and implement ``evaluate``."""

    t_max: int
    reeval_t_max: int
    n_params: int | None = None
    #: ``rng -> genome`` for genome-based learners (None for vector candidates)
    genome_factory: Any = None

    def __init__(self, task: dict[str, Any], direction: str = "maximize") -> None:
        self.task = task
        self.direction = direction

    def evaluate(
        self, candidate: Any, stopper: Stopper | None, seed: int, *, t_max: int | None = None,
        keep_curve: bool = True, trace: bool = False,
    ) -> Evaluation:
        raise NotImplementedError

    def reevaluate(self, candidate: Any, seed: int) -> Evaluation:
        """The no-stopping re-evaluation (``reeval_t_max`` steps, fixed start)."""
        return self.evaluate(candidate, None, seed, t_max=self.reeval_t_max, keep_curve=False)

    def to_json(self, candidate: Any) -> Any:
        """A JSON-safe form of a candidate (for the store)."""
        if isinstance(candidate, np.ndarray):
            return {"vector": candidate.tolist()}
        return {"genome": candidate.to_dict()}

    def from_json(self, data: Any) -> Any:
        if "vector" in data:
            return np.asarray(data["vector"], dtype=float)
        from gesp_evo.encodings import genome_from_dict

        return genome_from_dict(data["genome"])


class GymProblem(Problem):
    """A gymnasium task solved by a linear or MLP policy whose weights are the candidate."""

    def __init__(self, task: dict[str, Any], direction: str = "maximize") -> None:
        super().__init__(task, direction)
        self.t_max = int(task["t_max"])
        self.reeval_t_max = self.t_max
        try:
            self.env = gym.make(
                task["env_id"], max_episode_steps=self.t_max, disable_env_checker=True,
                **task.get("env_kwargs", {}),
            )
        except gym.error.Error as exc:
            raise UserError(f"task.env_id: {exc}") from None
        policy = task.get("policy") or {"type": "linear"}
        hidden = tuple(policy.get("hidden", [16])) if policy.get("type") == "mlp" else ()
        self.policy = MLPPolicy(self.env.observation_space, self.env.action_space, hidden)
        self.n_params = self.policy.n_params
        self.random_starts = bool(task.get("random_starts", True))

    def evaluate(
        self, candidate: Any, stopper: Stopper | None, seed: int, *, t_max: int | None = None,
        keep_curve: bool = True, trace: bool = False,
    ) -> Evaluation:
        self.policy.set_params(candidate)
        return rollout(self.env, self.policy, stopper, t_max or self.t_max, seed=seed,
                       keep_curve=keep_curve, trace=trace)


@dataclass
class EvalTask:
    """One evaluation to run anywhere: plain data only."""

    task: dict[str, Any]
    direction: str
    candidate: Any
    stopper: Stopper | None
    seed: int
    t_max: int | None = None
    keep_curve: bool = True
    #: keep what a speculative replay needs to cut the record (``rollout(trace=True)``)
    trace: bool = False

    def run(self) -> Evaluation:
        problem = get_problem(self.task, self.direction)
        if self.trace:
            return problem.evaluate(self.candidate, self.stopper, self.seed, t_max=self.t_max,
                                    keep_curve=self.keep_curve, trace=True)
        return problem.evaluate(self.candidate, self.stopper, self.seed, t_max=self.t_max,
                                keep_curve=self.keep_curve)


_CACHE: dict[str, Problem] = {}


def get_problem(task: dict[str, Any], direction: str = "maximize") -> Problem:
    """The process-wide problem instance for this task config (built on first use)."""
    from gesp_evo.experiment.registry import problem_class

    key = json.dumps([task, direction], sort_keys=True)
    problem = _CACHE.get(key)
    if problem is None:
        problem = problem_class(task["type"])(task, direction)
        _CACHE[key] = problem
    return problem


def clear_problems() -> None:
    """Drop this process's problems (and their simulators) now, while the interpreter can
    still run their finalisers cleanly; executors call it when a worker exits."""
    _CACHE.clear()
    import gc

    gc.collect()


def run_task(t: Any) -> Evaluation:
    """Run one task (the function executors map over): an ``EvalTask``, a nested ``BodyTask``,
    anything with a ``run()`` returning an ``Evaluation``."""
    return t.run()
