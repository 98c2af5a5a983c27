"""Linear and small MLP policies over a flat parameter vector, for gymnasium control tasks.

A policy is a callable ``policy(obs) -> action`` with ``reset()``: what ``rollout`` expects.
Continuous actions are ``tanh`` outputs scaled to the action bounds; discrete actions take the
arg-max of one output per action (a single-output sign test when there are two actions, which
keeps CartPole's linear policy at ``obs_dim + 1`` parameters).
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import numpy as np

from gesp_evo.errors import PolicyShapeError


class MLPPolicy:
    """``a = out(W_L ... tanh(W_1 [obs; 1]))``; ``hidden=()`` is the linear policy.

    Args:
        observation_space: a 1-D Box.
        action_space: a Box or a Discrete space.
        hidden: hidden layer widths.
        params: the flat vector (row-major weights of each layer, bias column last); may be set
            later with ``set_params``.
    """

    def __init__(
        self,
        observation_space: gym.Space,
        action_space: gym.Space,
        hidden: tuple[int, ...] = (),
        params: np.ndarray | None = None,
    ) -> None:
        if not isinstance(observation_space, gym.spaces.Box) or len(observation_space.shape) != 1:
            raise PolicyShapeError(f"needs a 1-D Box observation space, got {observation_space}")
        self.obs_dim = int(observation_space.shape[0])
        if isinstance(action_space, gym.spaces.Discrete):
            self.discrete = True
            self.n_actions = int(action_space.n)
            out = 1 if self.n_actions == 2 else self.n_actions
            self._start = int(action_space.start)
        elif isinstance(action_space, gym.spaces.Box):
            self.discrete = False
            out = int(np.prod(action_space.shape))
            low = np.asarray(action_space.low, dtype=np.float64).reshape(-1)
            high = np.asarray(action_space.high, dtype=np.float64).reshape(-1)
            self._mid = (high + low) / 2
            self._half = (high - low) / 2
            self._shape = action_space.shape
            self._dtype = action_space.dtype
        else:
            raise PolicyShapeError(f"unsupported action space {action_space}")
        self.sizes = (self.obs_dim, *tuple(int(h) for h in hidden), out)
        self.n_params = sum((a + 1) * b for a, b in zip(self.sizes[:-1], self.sizes[1:], strict=True))
        self._layers: list[tuple[np.ndarray, np.ndarray]] = []
        if params is not None:
            self.set_params(params)

    def set_params(self, params: np.ndarray) -> None:
        """Load a flat parameter vector of length ``n_params``."""
        p = np.asarray(params, dtype=np.float64).reshape(-1)
        if p.size != self.n_params:
            raise PolicyShapeError(f"policy needs {self.n_params} parameters, got {p.size}")
        layers = []
        i = 0
        for a, b in zip(self.sizes[:-1], self.sizes[1:], strict=True):
            w = p[i : i + (a + 1) * b].reshape(b, a + 1)
            layers.append((np.ascontiguousarray(w[:, :a]), np.ascontiguousarray(w[:, a])))
            i += (a + 1) * b
        self._layers = layers

    def reset(self) -> None:
        """Stateless: nothing to reset."""

    def __call__(self, obs: Any) -> Any:
        x = np.asarray(obs, dtype=np.float64)
        layers = self._layers
        last = len(layers) - 1
        for i, (w, b) in enumerate(layers):
            x = w @ x + b
            if i < last:
                x = np.tanh(x)
        if self.discrete:
            if self.n_actions == 2:
                return self._start + int(x[0] > 0.0)
            return self._start + int(np.argmax(x))
        return (self._mid + self._half * np.tanh(x)).astype(self._dtype).reshape(self._shape)
