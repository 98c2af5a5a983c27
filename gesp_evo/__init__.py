"""gesp-evo: evolve robot bodies and learn their controllers, with generalized early stopping."""

__version__ = "0.1.0"
