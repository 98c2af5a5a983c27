"""gesp-evo: evolve robot bodies and learn their controllers, with generalized early stopping."""

from gesp_evo import environments as _environments  # noqa: F401  (registers the gym envs)

__version__ = "0.1.0"
