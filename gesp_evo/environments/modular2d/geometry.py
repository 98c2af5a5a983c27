"""Attachment geometry of the 2D modules (docs/modular2d.md, "Modules"), as pure math with no pymunk.

Kept apart from the builder so the rules that decide *where* a child goes and *whether* it is
built can be tested (and reused by renderers or encodings) without a physics engine.

Conventions: a module's pose is its centre ``(x, y)`` and angle ``theta`` in the world frame.
A rectangle's local +y axis is its height axis; a child's local +y axis points away from its
parent, so the child's joint anchor in its own frame is ``(0, -e)`` (``e`` = half height of a
rectangle, radius of a circle).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from gesp_evo.environments.modular2d.body import ModuleParams

#: Site sign ``s`` per module kind: the direction to a site is ``pi/2 + s*alpha``.
SITE_SIGN: dict[str, dict[str, int]] = {
    "rect": {"left": -1, "right": 1, "top": 0},
    "circle": {"left": 1, "right": -1, "top": 0},
}
#: What the original code returns for ``x / 0`` in the rectangle boundary distance.
_DIV_ZERO = 10000.0
#: Pruning threshold of the original: a constant, not the local ground height.
PRUNE_HEIGHT = 5.0


@dataclass(frozen=True)
class Pose:
    """World pose of a module centre."""

    x: float
    y: float
    theta: float


@dataclass(frozen=True)
class Attachment:
    """Where a child hangs: the site on the parent and the child's pose.

    ``parent_anchor`` is the site in the parent's local frame and ``child_anchor`` the same
    point in the child's local frame (the two anchors of the pivot joint). ``ref`` is the
    child's angle minus the parent's at attach time; joint limits are centred on it.
    """

    site_x: float
    site_y: float
    parent_anchor: tuple[float, float]
    child_anchor: tuple[float, float]
    child: Pose
    ref: float


def site_offset(parent: ModuleParams, site: str) -> tuple[float, float, float]:
    """Direction ``phi``, distance ``d`` and angle offset ``s*alpha`` of a site in the parent's
    frame."""
    s = SITE_SIGN[parent.kind][site]
    phi = math.pi / 2 + s * parent.angle
    if parent.kind == "circle":
        d = parent.radius
    else:
        sin_phi = abs(math.sin(phi))
        cos_phi = abs(math.cos(phi))
        along_h = (parent.height / 2) / sin_phi if sin_phi != 0.0 else _DIV_ZERO
        along_w = (parent.width / 2) / cos_phi if cos_phi != 0.0 else _DIV_ZERO
        d = min(along_h, along_w)
    return phi, d, s * parent.angle


def child_extent(child: ModuleParams) -> float:
    """Distance ``e`` from a child's centre to its joint: half height (rect) or radius."""
    return child.height / 2 if child.kind == "rect" else child.radius


def attach(parent_pose: Pose, parent: ModuleParams, site: str, child: ModuleParams) -> Attachment:
    """Pose of ``child`` hung from ``site`` of ``parent`` at ``parent_pose``."""
    phi, d, turn = site_offset(parent, site)
    world_dir = parent_pose.theta + phi
    sx = parent_pose.x + d * math.cos(world_dir)
    sy = parent_pose.y + d * math.sin(world_dir)
    theta_s = parent_pose.theta + turn
    e = child_extent(child)
    cx = sx + e * math.cos(theta_s + math.pi / 2)
    cy = sy + e * math.sin(theta_s + math.pi / 2)
    return Attachment(
        site_x=sx,
        site_y=sy,
        parent_anchor=(d * math.cos(phi), d * math.sin(phi)),
        child_anchor=(0.0, -e),
        child=Pose(cx, cy, theta_s),
        ref=turn,
    )


def is_pruned(child: ModuleParams, pose: Pose, threshold: float = PRUNE_HEIGHT) -> bool:
    """The original's build-time pruning rule: a child whose centre sits too low is
    not built, nor is its subtree. The rectangle test uses the full diagonal, as the original
    did, and the threshold is a constant (5.0), not the ground height below the child."""
    if child.kind == "rect":
        return pose.y - math.sqrt(child.width**2 + child.height**2) < threshold
    return pose.y - child.radius < threshold
