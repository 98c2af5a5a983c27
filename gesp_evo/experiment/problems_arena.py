"""The exploration-arena problem: a candidate is the flat weight vector of an Elman controller
(or its feed-forward variant) for the default wheeled robot; f[t] is the share of grid cells
visited. The PyBullet world is built once per process."""

from __future__ import annotations

from typing import Any

from gesp_evo.evaluation import Evaluation, rollout
from gesp_evo.experiment.faults import inject
from gesp_evo.experiment.problems import Problem, env_kwargs_error
from gesp_evo.stopping import Stopper


class ArenaProblem(Problem):
    """Learn a controller for one arena (a shipped name or any arena YAML path)."""

    def __init__(self, task: dict[str, Any], direction: str = "maximize") -> None:
        super().__init__(task, direction)
        from gesp_evo.controllers.elman import Elman, elman_n_params
        from gesp_evo.environments.arena.env import ExploreArenaEnv

        kwargs = dict(task.get("env_kwargs") or {})
        steps = int(task["t_max"])
        try:
            env = ExploreArenaEnv(task.get("arena", "obstacles"), **kwargs)
            if env.max_steps != steps:  # the task's step count wins over the file's seconds
                env.close()
                env = ExploreArenaEnv(task.get("arena", "obstacles"), t_max=steps * env.dt,
                                      **kwargs)
        except (TypeError, ValueError) as exc:
            raise env_kwargs_error(kwargs, exc) from None
        self.env = env
        self.t_max = steps
        self.reeval_t_max = steps
        self.recurrent = task.get("controller", "elman") == "elman"
        obs_shape, act_shape = env.observation_space.shape, env.action_space.shape
        assert obs_shape is not None and act_shape is not None  # Box spaces
        n_in = int(obs_shape[0])
        n_out = int(act_shape[0])
        self._shape = {"n_in": n_in, "n_out": n_out, "recurrent": self.recurrent}
        self._elman = Elman
        self.n_params = elman_n_params(n_in, 8, n_out, self.recurrent)

    def evaluate(
        self, candidate: Any, stopper: Stopper | None, seed: int, *, t_max: int | None = None,
        keep_curve: bool = True, trace: bool = False,
    ) -> Evaluation:
        inject(seed)
        policy = self._elman(candidate, **self._shape)
        return rollout(self.env, policy, stopper, t_max or self.t_max, seed=seed,
                       keep_curve=keep_curve, trace=trace)
