"""A NEAT network as a gymnasium policy: the candidate is a ``NEATGenome``, not a vector.

``GymProblem`` builds this policy for ``task.policy.type: neat``; it has no ``n_params`` and
offers ``genome_factory`` instead (the network interface the NEAT learner needs). Discrete
actions take the arg-max output (ties go to the first, as Verma's ``a.index(max(a))``);
continuous actions are the outputs clipped to the action bounds.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import gymnasium as gym
import numpy as np

from gesp_evo.encodings.neat import NEATGenome
from gesp_evo.errors import PolicyShapeError


@dataclass(frozen=True)
class NEATInterface:
    """``rng -> minimal genome`` with the task's input and output counts (the genome factory
    of a task whose candidates are NEAT networks)."""

    n_inputs: int
    n_outputs: int

    def __call__(self, rng: np.random.Generator) -> NEATGenome:
        return NEATGenome.initial(self.n_inputs, self.n_outputs, rng)


class NEATPolicy:
    """``policy(obs) -> action`` for the genome last given to ``set_params``."""

    n_params = None

    def __init__(self, observation_space: gym.Space, action_space: gym.Space) -> None:
        if not isinstance(observation_space, gym.spaces.Box) or len(observation_space.shape) != 1:
            raise PolicyShapeError(f"needs a 1-D Box observation space, got {observation_space}")
        n_in = int(observation_space.shape[0])
        if isinstance(action_space, gym.spaces.Discrete):
            self.discrete = True
            n_out = int(action_space.n)
            self._start = int(action_space.start)
        elif isinstance(action_space, gym.spaces.Box):
            self.discrete = False
            n_out = int(np.prod(action_space.shape))
            self._low = np.asarray(action_space.low, dtype=np.float64).reshape(-1)
            self._high = np.asarray(action_space.high, dtype=np.float64).reshape(-1)
            self._shape, self._dtype = action_space.shape, action_space.dtype
        else:
            raise PolicyShapeError(f"unsupported action space {action_space}")
        self.genome_factory = NEATInterface(n_in, n_out)
        self._genome: NEATGenome | None = None

    def set_params(self, genome: Any) -> None:
        """Use ``genome`` (its interface must match the task's)."""
        if not isinstance(genome, NEATGenome):
            raise PolicyShapeError(f"a neat policy needs a NEATGenome, got {type(genome).__name__}")
        iface = self.genome_factory
        if (genome.n_inputs, genome.n_outputs) != (iface.n_inputs, iface.n_outputs):
            raise PolicyShapeError(f"genome has {genome.n_inputs} inputs / {genome.n_outputs} "
                                   f"outputs, the task needs {iface.n_inputs} / {iface.n_outputs}")
        genome.compile()
        self._genome = genome

    def reset(self) -> None:
        """Feed-forward: nothing to reset."""

    def __call__(self, obs: Any) -> Any:
        if self._genome is None:
            raise PolicyShapeError("neat policy: set_params(genome) first")
        out = self._genome.activate(np.asarray(obs, dtype=np.float64).reshape(-1).tolist())
        if self.discrete:
            return self._start + out.index(max(out))
        a = np.clip(np.asarray(out), self._low, self._high)
        return a.astype(self._dtype).reshape(self._shape)
