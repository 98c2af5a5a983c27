"""Which nodes of a body the original builder would create (docs/modular2d.md), without a simulator.

The original builds the tree in list order from the root at (5, 7), angle 0, and skips a node
(and so its whole subtree) when its centre would start too low: ``y - sqrt(w^2 + h^2) < 5`` for
a rectangle, ``y - r < 5`` for a circle (5.0 is a constant, not the local ground height). The
test depends on the attachment geometry, so we mirror it here operation by operation, including
the fact that the parent pose is read back from Box2D bodies, i.e. rounded to float32. That
rounding only matters for nodes whose test lands within float32 noise of 5.0, but it is what the
original did.

This is a pure helper for tests and analysis; the pymunk world has its own builder.
"""

from __future__ import annotations

import math

import numpy as np

from gesp_evo.environments.modular2d.body import BodySpec, ModuleParams

ROOT_POSITION = (5.0, 7.0)
GROUND_THRESHOLD = 5.0
#: Site sign ``s`` per module kind: direction phi = pi/2 + s*alpha.
SITE_SIGN = {
    "rect": {"left": -1.0, "right": 1.0, "top": 0.0},
    "circle": {"left": 1.0, "right": -1.0, "top": 0.0},
}


def _f32(x: float) -> float:
    return float(np.float32(x))


def _rect_site_distance(m: ModuleParams, angle: float) -> float:
    """Distance from a box centre to its boundary along ``angle``, computed as the original did
    (two candidate intersections, 10000 where a sine or cosine is exactly zero)."""
    z1ad = -1.0 if 0.5 * math.pi < angle < 1.5 * math.pi else 1.0
    z2ad = -1.0 if math.pi < angle < 2 * math.pi else 1.0
    s, c = math.sin(angle), math.cos(angle)
    if 2 * s == 0:
        z1 = (10000.0, 10000.0)
    else:
        z1 = ((m.height * c) / (2 * s) * z2ad, m.height / 2 * z2ad)
    if 2 * c == 0:
        z2 = (10000.0, 10000.0)
    else:
        z2 = (m.width / 2 * z1ad, (m.width * s) / (2 * c) * z1ad)
    d1 = math.sqrt(math.pow(z1[0], 2) + math.pow(z1[1], 2))
    d2 = math.sqrt(math.pow(z2[0], 2) + math.pow(z2[1], 2))
    return d2 if d2 < d1 else d1


def site_pose(
    parent: ModuleParams, px: float, py: float, pangle: float, site: str
) -> tuple[float, float, float]:
    """Global position and orientation of ``site`` on a parent at ``(px, py)``, ``pangle``."""
    s = SITE_SIGN[parent.kind][site]
    if parent.kind == "rect":
        angle = s * parent.angle + math.pi / 2
        d = _rect_site_distance(parent, angle)
        x = math.cos(pangle + angle) * d + px
        y = math.sin(pangle + angle) * d + py
        return x, y, pangle + angle - math.pi / 2
    angle = s * parent.angle + pangle
    x = math.cos(angle + math.pi / 2) * parent.radius + px
    y = math.sin(angle + math.pi / 2) * parent.radius + py
    return x, y, angle


def built_mask(body: BodySpec, *, float32: bool = True) -> list[bool]:
    """``True`` for every node the original builder would create, in node order."""
    n = len(body.nodes)
    built = [False] * n
    pose: list[tuple[float, float, float] | None] = [None] * n
    built[0] = True
    pose[0] = (ROOT_POSITION[0], ROOT_POSITION[1], 0.0)
    for i in range(1, n):
        node = body.nodes[i]
        parent_pose = pose[node.parent]
        if not built[node.parent] or parent_pose is None or node.site is None:
            continue
        sx, sy, theta = site_pose(body.nodes[node.parent].module, *parent_pose, node.site)
        m = node.module
        if m.kind == "rect":
            e = m.height / 2
            cx = math.cos(theta + math.pi / 2) * e + sx
            cy = math.sin(theta + math.pi / 2) * e + sy
            diagonal = math.sqrt(math.pow(m.width, 2) + math.pow(m.height, 2))
            too_low = cy - diagonal < GROUND_THRESHOLD
        else:
            cx = math.cos(theta + math.pi / 2) * m.radius + sx
            cy = math.sin(theta + math.pi / 2) * m.radius + sy
            too_low = cy - m.radius < GROUND_THRESHOLD
        if too_low:
            continue
        built[i] = True
        pose[i] = (_f32(cx), _f32(cy), _f32(theta)) if float32 else (cx, cy, theta)
    return built


def built_counts(body: BodySpec, *, float32: bool = True) -> tuple[int, int]:
    """``(bodies, joints)`` the original builder would create; joints = bodies - 1."""
    n = sum(built_mask(body, float32=float32))
    return n, n - 1
