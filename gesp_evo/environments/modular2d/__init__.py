"""The 2D modular-creature world on pymunk (a rebuild of gym_rem2D)."""

from gesp_evo.environments.modular2d.body import (
    NODE_LIMIT,
    SITES,
    BodySpec,
    BodySpecError,
    ModuleParams,
    Node,
    Oscillator,
    single_module_body,
)

__all__ = [
    "NODE_LIMIT",
    "SITES",
    "BodySpec",
    "BodySpecError",
    "ModuleParams",
    "Node",
    "Oscillator",
    "single_module_body",
]
