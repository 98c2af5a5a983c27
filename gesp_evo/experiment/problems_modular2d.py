"""The 2D creature problem: a candidate is a body genome (body and oscillator genes together).

Training runs the pymunk world in ``train`` mode (``t_max`` frames, x < 0 ends the episode);
the no-stopping re-evaluation runs it in ``test`` mode for ``reeval_t_max`` frames with no kill,
as the original's ``ev_best`` did. The environment is built once per process and each candidate
only swaps the body.
"""

from __future__ import annotations

import functools
from typing import Any

from gesp_evo.encodings import GENOMES, genome_from_dict
from gesp_evo.errors import ConfigError
from gesp_evo.evaluation import Evaluation, rollout
from gesp_evo.experiment import config as C
from gesp_evo.experiment.faults import inject
from gesp_evo.experiment.problems import ControlledBody, Problem, env_kwargs_error
from gesp_evo.stopping import Stopper


class Modular2DProblem(Problem):
    """Evolve bodies of one encoding on one terrain."""

    def __init__(self, task: C.Modular2DTask, direction: str = "maximize") -> None:
        super().__init__(task, direction)
        from gesp_evo.environments.modular2d.env import Modular2DEnv

        self.t_max = task.t_max
        self.reeval_t_max = task.reeval_t_max
        cls: Any = GENOMES.get(task.genome.type)
        if cls is None:
            raise ConfigError(f"task.genome.type: unknown encoding {task.genome.type!r}")
        params = dict(task.genome.params)
        try:
            self.genome_factory = functools.partial(cls.random, **params)
        except TypeError as exc:
            raise ConfigError(f"task.genome.params: {exc}") from None
        kwargs = dict(task.env_kwargs)
        self._make = functools.partial(Modular2DEnv, None, task.terrain, **kwargs)
        try:
            self.train_env = self._make(mode="train", t_max=self.t_max)
        except (TypeError, ValueError) as exc:
            raise env_kwargs_error(kwargs, exc) from None
        self._test_env: Any = None

    def evaluate(
        self, candidate: Any, stopper: Stopper | None, seed: int, *, t_max: int | None = None,
        keep_curve: bool = True, trace: bool = False,
    ) -> Evaluation:
        env = self.train_env
        inject(seed)
        env.set_body(candidate.decode())
        return rollout(env, None, stopper, t_max or self.t_max, seed=seed, keep_curve=keep_curve, trace=trace)

    def reevaluate(self, candidate: Any, seed: int) -> Evaluation:
        if self._test_env is None:
            self._test_env = self._make(mode="test", t_max=self.reeval_t_max)
        self._test_env.set_body(candidate.decode())
        return rollout(self._test_env, None, None, self.reeval_t_max, seed=seed, keep_curve=False)

    # -- nested runs: the body apart from its controller ----------------------------------
    def decode_body(self, genome: Any) -> Any:
        """The body a genome encodes, its own oscillator genes dropped."""
        from gesp_evo.controllers.modular2d import body_without_controller

        return body_without_controller(genome.decode())

    def controller_space(self, body: Any) -> Any:
        from gesp_evo.controllers.modular2d import controller_space

        return controller_space(body)

    def evaluate_controller(
        self, body: Any, space: Any, x: Any, stopper: Stopper | None, seed: int, *,
        keep_curve: bool = True, trace: bool = False,
    ) -> Evaluation:
        """One inner evaluation: ``body`` driven by the normalised controller ``x``."""
        from gesp_evo.controllers.modular2d import apply_controller

        env = self.train_env
        inject(seed)
        env.set_body(apply_controller(body, x, space))
        return rollout(env, None, stopper, self.t_max, seed=seed, keep_curve=keep_curve, trace=trace)

    def to_json(self, candidate: Any) -> Any:
        if isinstance(candidate, ControlledBody):
            return {"genome": candidate.genome.to_dict(), "controller": list(candidate.controller)}
        return super().to_json(candidate)

    def from_json(self, data: Any) -> Any:
        genome = genome_from_dict(data["genome"])
        if data.get("controller") is not None:
            return ControlledBody(genome, tuple(float(v) for v in data["controller"]))
        return genome

