"""gesp-evo: evolve robot bodies and learn their controllers, with generalized early stopping.

Importing the package imports none of its parts, so ``import gesp_evo.stopping`` loads numpy and
nothing else. The gym ids (``gesp_evo/Modular2D-v0``, ``gesp_evo/ExploreArena-v0``,
``gesp_evo/SuperMarioTiles-v0``) are registered by ``import gesp_evo.environments``, or by
``gym.make("gesp_evo.environments:gesp_evo/ExploreArena-v0")``, which imports it first.
"""

__version__ = "0.1.0"
