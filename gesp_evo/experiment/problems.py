"""Problems: what a candidate is for a task, and how one is evaluated.

A problem is built from the task's validated config (so a worker process can rebuild it from data),
keeps its simulator alive between evaluations, and turns one candidate into one ``Evaluation``
through ``rollout``. Problems are cached per process: an executor sends only the task config,
the candidate and the stopper, never a live simulator.
"""

from __future__ import annotations

import json
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
from pydantic import BaseModel

import gesp_evo.environments  # noqa: F401  (registers the gym ids a task may name)
from gesp_evo.controllers.linear import MLPPolicy
from gesp_evo.errors import ConfigError, MissingExtraError
from gesp_evo.evaluation import Evaluation, rollout
from gesp_evo.experiment import config as C
from gesp_evo.experiment.faults import inject
from gesp_evo.stopping import Stopper, StopperError

#: the environment seed of every evaluation of a gym task with ``random_starts: false``
FIXED_START_SEED = 0


class Problem:
    """Base class. Subclasses set ``t_max`` and ``n_params`` (vector candidates) or
    ``genome_cls`` (genome candidates), and implement ``evaluate``."""

    t_max: int
    reeval_t_max: int
    n_params: int | None = None
    #: ``rng -> genome`` for genome-based learners (None for vector candidates)
    genome_factory: Any = None

    def __init__(self, task: C.GymTask | C.Modular2DTask | C.ArenaTask,
                 direction: str = "maximize") -> None:
        self.task = task
        self.direction = direction

    def evaluate(
        self, candidate: Any, stopper: Stopper | None, seed: int, *, t_max: int | None = None,
        keep_curve: bool = True, trace: bool = False,
    ) -> Evaluation:
        raise NotImplementedError

    # -- nested runs: a body apart from its controller (tasks with bodies override these) --------
    def decode_body(self, genome: Any) -> Any:
        """The body a genome encodes, without its controller."""
        raise ConfigError(f"task.type={self.task.type!r} has no body to evolve in a nested run")

    def controller_space(self, body: Any) -> Any:
        """The controller vector ``body`` needs (``.size``, and ``.joint_paths`` to inherit)."""
        raise ConfigError(f"task.type={self.task.type!r} has no body to evolve in a nested run")

    def evaluate_controller(
        self, body: Any, space: Any, x: Any, stopper: Stopper | None, seed: int, *,
        keep_curve: bool = True, trace: bool = False,
    ) -> Evaluation:
        """One inner evaluation: ``body`` driven by the (normalised) controller ``x``."""
        raise ConfigError(f"task.type={self.task.type!r} has no body to evolve in a nested run")

    def inherit_controller(self, parent_space: Any, parent_x: np.ndarray, child_space: Any
                           ) -> np.ndarray:
        """A child body's first controller from its parent's best (``nested.init: inherit``):
        by default the 2D bodies' rule, joints matched by their path from the root."""
        from gesp_evo.controllers.modular2d import inherit_controller

        return inherit_controller(parent_space, parent_x, child_space)

    def body_type(self, body: Any) -> Any:
        """The key of the controller archive (``nested.init: archive``): bodies of one type
        have controllers of one shape."""
        raise ConfigError(f"task.type={self.task.type!r} has no body types for a "
                        f"controller archive")

    def reevaluate(self, candidate: Any, seed: int) -> Evaluation:
        """The no-stopping re-evaluation (``reeval_t_max`` steps, fixed start)."""
        return self.evaluate(candidate, None, seed, t_max=self.reeval_t_max, keep_curve=False)

    def picture(self, best: Any, stem: Path, frames: int) -> Path | None:
        """A picture of a run's best solution for the report: ``best`` is its stored JSON
        (``to_json``), the file goes at ``stem`` with the suffix it needs, ``frames`` bounds an
        animation. None: this world draws none. The report draws the shipped worlds itself (a
        2D creature's GIF, an arena's path); a world registered from outside overrides this to
        have its best shown there (docs/extending.md, "A world")."""
        return None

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


class ControlledBody:
    """A body genome with a learned controller (a nested run's result): ``decode`` gives the
    body driven by that controller, so replay and re-evaluation treat it like any genome."""

    def __init__(self, genome: Any, controller: tuple[float, ...]) -> None:
        self.genome = genome
        self.controller = controller

    def decode(self) -> Any:
        """The 2D body driven by the controller (arena problems read the parts instead)."""
        from gesp_evo.controllers.modular2d import apply_controller, body_without_controller

        return apply_controller(body_without_controller(self.genome.decode()),
                                np.asarray(self.controller, dtype=float))


class GymProblem(Problem):
    """A gymnasium task solved by a linear or MLP policy whose weights are the candidate."""

    def __init__(self, task: C.GymTask, direction: str = "maximize") -> None:
        super().__init__(task, direction)
        self.t_max = task.t_max
        self.reeval_t_max = self.t_max
        kwargs = dict(task.env_kwargs)
        try:
            self.env = gym.make(
                task.env_id, max_episode_steps=self.t_max, disable_env_checker=True, **kwargs,
            )
        except gym.error.DependencyNotInstalled as exc:
            raise MissingExtraError(f"task.env_id: {exc}") from None
        except gym.error.Error as exc:
            raise ConfigError(f"task.env_id: {exc}") from None
        except (TypeError, ValueError) as exc:
            raise env_kwargs_error(kwargs, exc) from None
        if kwargs:  # a bad value often shows only when the physics runs: try one step now
            try:
                from gesp_evo.evaluation import null_action

                self.env.reset(seed=FIXED_START_SEED)
                self.env.step(null_action(self.env.action_space))
            except Exception as exc:
                raise env_kwargs_error(kwargs, exc) from None
        policy = task.policy
        self.policy: Any
        if policy.type == "neat":  # candidates are NEAT genomes (gesp_evo.evolvers.neat)
            from gesp_evo.controllers.neat import NEATPolicy

            self.policy = NEATPolicy(self.env.observation_space, self.env.action_space)
            self.genome_factory = self.policy.genome_factory
        else:
            hidden = tuple(policy.hidden) if policy.type == "mlp" else ()
            self.policy = MLPPolicy(self.env.observation_space, self.env.action_space, hidden)
        self.n_params = self.policy.n_params
        #: False: every evaluation (and re-evaluation) starts from the one state
        #: ``FIXED_START_SEED`` gives; True: each from the state its own seed gives
        self.random_starts = task.random_starts

    def evaluate(
        self, candidate: Any, stopper: Stopper | None, seed: int, *, t_max: int | None = None,
        keep_curve: bool = True, trace: bool = False,
    ) -> Evaluation:
        inject(seed)
        self.policy.set_params(candidate)
        if not self.random_starts:
            seed = FIXED_START_SEED
        return rollout(self.env, self.policy, stopper, t_max or self.t_max, seed=seed,
                       keep_curve=keep_curve, trace=trace)


@dataclass
class EvalTask:
    """One evaluation to run anywhere: plain data only (``task`` is the validated task config)."""

    task: C.GymTask | C.Modular2DTask | C.ArenaTask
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
        try:
            if self.trace:
                return problem.evaluate(self.candidate, self.stopper, self.seed,
                                        t_max=self.t_max, keep_curve=self.keep_curve, trace=True)
            return problem.evaluate(self.candidate, self.stopper, self.seed, t_max=self.t_max,
                                    keep_curve=self.keep_curve)
        except StopperError:  # a stopper used outside its contract is a bug of the run's set-up
            raise
        except Exception as exc:  # a candidate that cannot be built or run is a result
            return self.failed(f"{type(exc).__name__}: {exc}")

    def failed(self, error: str) -> Evaluation:
        """This task's ``failed`` record: no step, an empty curve where one is kept, the
        empty trace where one is asked for."""
        return Evaluation.failed(error, self.direction,
                                 curve=np.zeros(0) if self.keep_curve else None,
                                 extra={"asked": 0, "descriptors": None} if self.trace else {})


def failed_evaluation(task: Any, error: str) -> Evaluation:
    """The ``failed`` record of a task that raised or whose worker died (``task.failed``):
    shaped as the task's own result would be, so every consumer reads it like any other."""
    return task.failed(error)


def env_kwargs_error(kwargs: dict[str, Any], exc: BaseException) -> BaseException:
    """What to raise when building an environment with ``task.env_kwargs`` raised ``exc``
    (a ``TypeError`` or ``ValueError``): a one-line config error naming the keyword arguments,
    or ``exc`` itself when there were none or it is already one of the project's own errors."""
    if not kwargs or type(exc).__module__.startswith("gesp_evo"):
        return exc
    msg = " ".join(str(exc).split()) or type(exc).__name__
    return ConfigError(f"task.env_kwargs {kwargs!r}: {msg}")


_CACHE: dict[str, Problem] = {}


def get_problem(task: C.GymTask | C.Modular2DTask | C.ArenaTask | Mapping[str, Any],
                direction: str = "maximize") -> Problem:
    """The process-wide problem instance for this task config (built on first use).

    Args:
        task: the validated ``task`` section of an experiment config, or that section as a
            mapping (e.g. read back from a store), validated here.
        direction: ``"maximize"`` or ``"minimize"``.

    Returns:
        The cached problem for this task and direction (its simulator kept alive between
        evaluations).

    Raises:
        ConfigError: the mapping is not a valid task, or its ``task.type`` is unknown.
        MissingExtraError: the task needs an extra that is not installed.
    """
    from gesp_evo.experiment.registry import problem_class

    model = task if isinstance(task, BaseModel) else _validate_task(task)
    key = json.dumps([model.model_dump(mode="json", by_alias=True), direction], sort_keys=True)
    problem = _CACHE.get(key)
    if problem is None:
        problem = problem_class(model.type)(model, direction)
        _CACHE[key] = problem
    return problem


def _validate_task(data: Mapping[str, Any]) -> C.GymTask | C.Modular2DTask | C.ArenaTask:
    from pydantic import TypeAdapter, ValidationError

    try:
        return TypeAdapter(C.TaskConfig).validate_python(dict(data))
    except ValidationError as exc:
        raise ConfigError(C.format_error(exc, "task")) from None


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
