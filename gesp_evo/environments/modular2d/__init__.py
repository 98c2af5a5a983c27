"""The 2D modular-creature world on pymunk (a rebuild of gym_rem2D).

``BodySpec`` and friends import nothing heavy; the world itself (``Modular2DEnv``, the builder,
the renderer) loads pymunk on first access, so encodings can use body specs cheaply. Snapshots
and replay files of a rollout are written by ``gesp_evo.experiment.video``.
"""

from importlib import import_module
from typing import Any

from gesp_evo.environments.modular2d.body import (
    NODE_LIMIT,
    SITES,
    BodySpec,
    BodySpecError,
    ModuleParams,
    Node,
    Oscillator,
    default_body,
    single_module_body,
)
from gesp_evo.environments.modular2d.terrain import (
    Terrain,
    TerrainError,
    available_terrains,
    load_terrain,
)

_LAZY = {
    "Modular2DEnv": "env",
    "COMPILED_LOOP": "env",
    "body_counts": "env",
    "PhysicsParams": "builder",
    "BuiltBody": "builder",
    "build_body": "builder",
    "draw_frame": "render",
    "random_body": "random_bodies",
}


def __getattr__(name: str) -> Any:
    if name in _LAZY:
        return getattr(import_module(f"{__name__}.{_LAZY[name]}"), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


__all__ = [
    "NODE_LIMIT",
    "SITES",
    "BodySpec",
    "BodySpecError",
    "ModuleParams",
    "Node",
    "Oscillator",
    "Terrain",
    "TerrainError",
    "available_terrains",
    "default_body",
    "load_terrain",
    "single_module_body",
    *_LAZY,
]
