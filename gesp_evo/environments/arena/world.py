"""Build an ``ArenaSpec`` into a PyBullet client: floor, walls and obstacles as static bodies.

The floor is one static plane rather than the scene's 8 x 8 tiles: the tiles' 1 mm gaps only add
edge contacts (bumps) for 3 cm wheels, and a plane is cheaper.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np

from gesp_evo.environments.arena.spec import ArenaSpec

WALL_RGBA = [0.75, 0.75, 0.75, 1.0]
OBSTACLE_RGBA = [0.8, 0.45, 0.2, 1.0]


def _static(p: Any, col: int, vis: int, pos: list[float], yaw: float) -> int:
    return p.createMultiBody(baseMass=0.0, baseCollisionShapeIndex=col,
                             baseVisualShapeIndex=vis, basePosition=pos,
                             baseOrientation=p.getQuaternionFromEuler([0.0, 0.0, yaw]))


def build_world(p: Any, arena: ArenaSpec, *, visual: bool = False) -> dict[str, list[int]]:
    """Create the arena's static bodies; returns their ids by kind (floor, walls, obstacles)."""
    p.setGravity(0, 0, -9.81)
    p.setPhysicsEngineParameter(fixedTimeStep=arena.physics_dt, numSubSteps=0,
                                numSolverIterations=arena.solver_iterations,
                                deterministicOverlappingPairs=1)
    ids: dict[str, list[int]] = {"floor": [], "walls": [], "obstacles": []}
    plane = p.createCollisionShape(p.GEOM_PLANE)
    plane_vis = (p.createVisualShape(p.GEOM_BOX, halfExtents=[arena.size / 2, arena.size / 2,
                                                              0.0005],
                                     rgbaColor=[0.95, 0.95, 0.9, 1]) if visual else -1)
    floor = _static(p, plane, plane_vis, [0, 0, 0], 0.0)
    p.changeDynamics(floor, -1, lateralFriction=arena.floor_friction)
    ids["floor"].append(floor)
    for w in arena.walls:
        half = [w.length / 2, w.thickness / 2, w.height / 2]
        col = p.createCollisionShape(p.GEOM_BOX, halfExtents=half)
        vis = p.createVisualShape(p.GEOM_BOX, halfExtents=half, rgbaColor=WALL_RGBA) if visual \
            else -1
        cx, cy = w.centre
        ids["walls"].append(_static(p, col, vis, [cx, cy, w.height / 2], w.yaw))
    for o in arena.obstacles:
        if o.type == "box":
            half = [s / 2 for s in o.size]
            col = p.createCollisionShape(p.GEOM_BOX, halfExtents=half)
            vis = p.createVisualShape(p.GEOM_BOX, halfExtents=half,
                                      rgbaColor=OBSTACLE_RGBA) if visual else -1
            pos = [o.position[0], o.position[1], o.size[2] / 2]
            ids["obstacles"].append(_static(p, col, vis, pos, o.yaw))
        elif o.type == "cylinder":
            col = p.createCollisionShape(p.GEOM_CYLINDER, radius=o.radius, height=o.height)
            vis = p.createVisualShape(p.GEOM_CYLINDER, radius=o.radius, length=o.height,
                                      rgbaColor=OBSTACLE_RGBA) if visual else -1
            pos = [o.position[0], o.position[1], o.height / 2]
            ids["obstacles"].append(_static(p, col, vis, pos, 0.0))
        else:  # mesh: exact triangles, world coordinates, as a static concave shape
            v = np.asarray(o.vertices, dtype=float).tolist()
            f = np.asarray(o.faces, dtype=np.int64).reshape(-1).tolist()
            col = p.createCollisionShape(p.GEOM_MESH, vertices=v, indices=f)
            vis = p.createVisualShape(p.GEOM_MESH, vertices=v, indices=f,
                                      rgbaColor=OBSTACLE_RGBA) if visual else -1
            ids["obstacles"].append(_static(p, col, vis, [0, 0, 0], 0.0))
    return ids


def yaw_of(quaternion: tuple[float, float, float, float]) -> float:
    """Heading (rad) of an (x, y, z, w) quaternion, without a PyBullet call."""
    x, y, z, w = quaternion
    return math.atan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))
