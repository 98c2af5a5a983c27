"""Simulated environments, registered with gymnasium when ``gesp_evo.environments`` is imported.

Registration uses entry-point strings, so importing this package does not import pymunk or
PyBullet; they load on the first ``gym.make``. ``gym.make("gesp_evo.environments:gesp_evo/
Modular2D-v0")`` imports this package itself, in a process that has not.
"""

import gymnasium as gym

_ENVS = {
    "gesp_evo/Modular2D-v0": "gesp_evo.environments.modular2d.env:Modular2DEnv",
    "gesp_evo/ExploreArena-v0": "gesp_evo.environments.arena.env:ExploreArenaEnv",
    "gesp_evo/SuperMarioTiles-v0": "gesp_evo.environments.mario:SuperMarioTilesEnv",
}


def register_envs() -> None:
    """Register the project's environments with gymnasium (idempotent)."""
    for env_id, entry_point in _ENVS.items():
        if env_id not in gym.registry:
            gym.register(id=env_id, entry_point=entry_point)


register_envs()
