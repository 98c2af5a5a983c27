"""PyBullet exploration arenas (the NIPES "explore" task): YAML arena specs, a wheeled robot
with ray distance sensors, the coverage objective, the gymnasium env and top-down pictures.

Importing this package does not import PyBullet or matplotlib; they load when an env is built
or a picture drawn.
"""

from gesp_evo.environments.arena.coverage import CoverageGrid
from gesp_evo.environments.arena.render import render_arena_png
from gesp_evo.environments.arena.robot import DistanceSensorSpec, RobotSpec, WheelSpec
from gesp_evo.environments.arena.spec import (
    ArenaSpec,
    ArenaSpecError,
    load_arena,
    resolve_arena_path,
    shipped_arenas,
    shipped_dir,
)

__all__ = [
    "ArenaSpec",
    "ArenaSpecError",
    "CoverageGrid",
    "DistanceSensorSpec",
    "RobotSpec",
    "WheelSpec",
    "load_arena",
    "render_arena_png",
    "resolve_arena_path",
    "shipped_arenas",
    "shipped_dir",
]
