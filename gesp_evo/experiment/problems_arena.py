"""The exploration-arena problem: a candidate is the flat weight vector of an Elman controller
(or its feed-forward variant) for the default wheeled robot; f[t] is the share of grid cells
visited. The PyBullet world is built once per process.

With ``task.genome`` (a wheeled body encoding, ``gesp_evo.encodings.wheeled``) the problem also
serves nested runs: ``decode_body`` gives a genome's ``RobotSpec``, ``controller_space`` the
Elman network sized by it (``gesp_evo.controllers.arena``), ``evaluate_controller`` one
inner evaluation of that body driven by a controller vector. The env swaps bodies in place
(``ExploreArenaEnv.set_robot``), so a worker keeps one PyBullet server whatever it evaluates, and
the same body evaluated in any worker gives the same result.
"""

from __future__ import annotations

import functools
from typing import Any

import numpy as np

from gesp_evo.errors import ConfigError
from gesp_evo.evaluation import Evaluation, rollout
from gesp_evo.experiment import config as C
from gesp_evo.experiment.faults import inject
from gesp_evo.experiment.problems import Problem, env_kwargs_error
from gesp_evo.stopping import Stopper


class ArenaProblem(Problem):
    """Learn a controller for one arena (a shipped name or any arena YAML path), or, with a
    body encoding, bodies and their controllers (nested runs)."""

    def __init__(self, task: C.ArenaTask, direction: str = "maximize") -> None:
        super().__init__(task, direction)
        from gesp_evo.controllers.elman import Elman, elman_n_params
        from gesp_evo.environments.arena.env import ExploreArenaEnv

        self.genome_factory = _genome_factory(task.genome)
        kwargs = dict(task.env_kwargs)
        steps = task.t_max
        try:
            env = ExploreArenaEnv(task.arena, **kwargs)
            if env.max_steps != steps:  # the task's step count wins over the file's seconds
                env.close()
                env = ExploreArenaEnv(task.arena, t_max=steps * env.dt,
                                      **kwargs)
        except (TypeError, ValueError) as exc:
            raise env_kwargs_error(kwargs, exc) from None
        self.env = env
        self.robot = env.robot_spec
        self.t_max = steps
        self.reeval_t_max = steps
        self.recurrent = task.controller == "elman"
        obs_shape, act_shape = env.observation_space.shape, env.action_space.shape
        assert obs_shape is not None and act_shape is not None  # Box spaces
        n_in = int(obs_shape[0])
        n_out = int(act_shape[0])
        self._shape: dict[str, Any] = {"n_in": n_in, "n_out": n_out, "recurrent": self.recurrent}
        self._elman = Elman
        self.n_params = elman_n_params(n_in, 8, n_out, self.recurrent)

    def evaluate(
        self, candidate: Any, stopper: Stopper | None, seed: int, *, t_max: int | None = None,
        keep_curve: bool = True, trace: bool = False,
    ) -> Evaluation:
        from gesp_evo.experiment.problems import ControlledBody

        if isinstance(candidate, ControlledBody):  # a nested run's stored body + controller
            body = self.decode_body(candidate.genome)
            space = self.controller_space(body)
            return self.evaluate_controller(body, space, np.asarray(candidate.controller),
                                            stopper, seed, keep_curve=keep_curve, trace=trace,
                                            t_max=t_max)
        inject(seed)
        self.env.set_robot(self.robot)  # no-op unless a nested evaluation swapped the body
        policy = self._elman(candidate, **self._shape)
        return rollout(self.env, policy, stopper, t_max or self.t_max, seed=seed,
                       keep_curve=keep_curve, trace=trace)

    def drive(self, candidate: Any, seed: int) -> tuple[np.ndarray, dict[str, Any]]:
        """A flat ``candidate``'s controller driven for ``t_max`` steps without stopping: the
        robot's positions (the start first, then one per step) and the last step's info (what
        the report's trajectory picture draws)."""
        policy = self._elman(candidate, **self._shape)
        env = self.env
        obs, info = env.reset(seed=seed)
        if hasattr(policy, "reset"):
            policy.reset()
        points = [info["position"]]
        for _ in range(self.t_max):
            obs, _r, terminated, truncated, info = env.step(policy(obs))
            points.append(info["position"])
            if terminated or truncated:
                break
        return np.asarray(points), info

    # -- nested runs: a body and its controller apart --------------------------------------
    def decode_body(self, genome: Any) -> Any:
        """The ``RobotSpec`` a body genome encodes, checked against the arena's start pose.

        Raises:
            ArenaSpecError: the body does not fit at the start (the nested loop records the
                body as failed).
        """
        from gesp_evo.environments.arena.env import check_start

        body = genome.decode()
        check_start(self.env.arena, body)
        return body

    def controller_space(self, body: Any) -> Any:
        from gesp_evo.controllers.arena import controller_space

        return controller_space(body, self.recurrent)

    def body_type(self, body: Any) -> tuple[int, int]:
        """``(wheels, sensors)``: the controller archive's key (bodies of one type share a
        controller shape)."""
        return int(body.n_wheels), int(body.n_sensors)

    def inherit_controller(self, parent_space: Any, parent_x: Any, child_space: Any) -> np.ndarray:
        from gesp_evo.controllers.arena import inherit_controller

        return inherit_controller(parent_space, np.asarray(parent_x, dtype=float), child_space)

    def evaluate_controller(
        self, body: Any, space: Any, x: Any, stopper: Stopper | None, seed: int, *,
        keep_curve: bool = True, trace: bool = False, t_max: int | None = None,
    ) -> Evaluation:
        """One inner evaluation: ``body`` driven by the controller vector ``x`` (used as the
        network's weights, see ``gesp_evo.controllers.arena``)."""
        inject(seed)
        self.env.set_robot(body)
        policy = self._elman(space.weights(x), n_in=space.n_in, n_out=space.n_out,
                             recurrent=space.recurrent)
        return rollout(self.env, policy, stopper, t_max or self.t_max, seed=seed,
                       keep_curve=keep_curve, trace=trace)

    def to_json(self, candidate: Any) -> Any:
        from gesp_evo.experiment.problems import ControlledBody

        if isinstance(candidate, ControlledBody):
            return {"genome": candidate.genome.to_dict(), "controller": list(candidate.controller)}
        return super().to_json(candidate)

    def from_json(self, data: Any) -> Any:
        if "genome" in data and data.get("controller") is not None:
            from gesp_evo.encodings import genome_from_dict
            from gesp_evo.experiment.problems import ControlledBody

            return ControlledBody(genome_from_dict(data["genome"]),
                                  tuple(float(v) for v in data["controller"]))
        return super().from_json(data)


def _genome_factory(genome: C.GenomeConfig | None) -> Any:
    """``rng -> body genome`` for ``task.genome`` (None without one: a flat controller run).

    Raises:
        ConfigError: an encoding that does not make arena bodies, or bad ``params``.
    """
    if genome is None:
        return None
    from gesp_evo.encodings import GENOMES
    from gesp_evo.encodings.base import EncodingError

    cls: Any = GENOMES.get(genome.type)
    if cls is None or getattr(cls, "task", None) != "arena":
        raise ConfigError(f"task.genome.type: {genome.type!r} does not encode arena bodies "
                        f"(arena encodings: {', '.join(arena_encodings())})")
    params = dict(genome.params)
    check = getattr(cls, "check_params", None)
    try:
        if check is not None:
            check(**params)
    except TypeError as exc:
        raise ConfigError(f"task.genome.params: {exc}") from None
    except EncodingError as exc:
        raise ConfigError(f"task.genome.params.{exc}") from None
    return functools.partial(cls.random, **params)


def arena_encodings() -> list[str]:
    """Registered body encodings whose bodies are arena robots."""
    from gesp_evo.encodings import GENOMES

    return sorted(k for k, c in GENOMES.items() if getattr(c, "task", None) == "arena")
