"""Pictures of a wheeled body: a top view (chassis, wheels, caster, sensor rays) beside the arena
it runs in, with the body's footprint at the start and optionally its visited cells and path.

What ``gesp-evo arena show ARENA --body GENOME.json`` and the nested report draw, so a decoded
body can be checked by eye (which wheels the repair moved, where the caster went, what each
sensor sees). matplotlib's object API on the Agg canvas, no pyplot state.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np

from gesp_evo.environments.arena.render import draw_floor
from gesp_evo.environments.arena.robot import RobotSpec
from gesp_evo.environments.arena.spec import ArenaSpec, load_arena


def _rotate(points: np.ndarray, x: float, y: float, yaw: float) -> np.ndarray:
    c, s = math.cos(yaw), math.sin(yaw)
    p = np.asarray(points, dtype=float)
    return np.column_stack([x + c * p[:, 0] - s * p[:, 1], y + s * p[:, 0] + c * p[:, 1]])


def _box(cx: float, cy: float, hx: float, hy: float) -> np.ndarray:
    return np.array([[cx - hx, cy - hy], [cx + hx, cy - hy], [cx + hx, cy + hy],
                     [cx - hx, cy + hy]])


def draw_body(ax: Any, robot: RobotSpec, pose: tuple[float, float, float] = (0.0, 0.0, 0.0),
              *, rays: bool = True, ray_scale: float = 1.0) -> None:
    """Draw ``robot`` from above at ``pose`` (x, y, yaw) on a matplotlib axes: chassis (blue),
    wheels (black, numbered in action order), caster (grey), sensors (red dots, numbered in
    observation order) with their ray fans (``ray_scale`` times the range)."""
    from matplotlib.patches import Circle, Polygon

    x, y, yaw = pose
    L, W, _ = robot.chassis_size
    ax.add_patch(Polygon(_rotate(_box(0, 0, L / 2, W / 2), x, y, yaw), closed=True,
                         facecolor="#9ec5fe", edgecolor="#1d4ed8", lw=1.0, zorder=4))
    for i, w in enumerate(robot.wheels):
        wx, wy, _ = w.position
        ax.add_patch(Polygon(_rotate(_box(wx, wy, w.radius, w.width / 2), x, y, yaw),
                             closed=True, facecolor="#222222", edgecolor="black", zorder=5))
        if rays:
            tx, ty = _rotate(np.array([[wx, wy + math.copysign(0.02, wy)]]), x, y, yaw)[0]
            ax.text(tx, ty, str(i), fontsize=6, ha="center", va="center", zorder=7)
    if robot.caster:
        cx, cy = _rotate(np.array([robot.caster_position]), x, y, yaw)[0]
        ax.add_patch(Circle((cx, cy), robot.caster_radius, facecolor="#999999",
                            edgecolor="#555555", zorder=5))
    for k, s in enumerate(robot.sensors):
        p0 = _rotate(np.array([s.position[:2]]), x, y, yaw)[0]
        if rays:
            for d in s.ray_directions():
                end = np.asarray(s.position[:2]) + ray_scale * s.range * d[:2]
                p1 = _rotate(np.array([end]), x, y, yaw)[0]
                ax.plot([p0[0], p1[0]], [p0[1], p1[1]], color="#dc2626", lw=0.5, alpha=0.6,
                        zorder=3)
            ax.text(p0[0], p0[1], f" s{k}", fontsize=6, color="#dc2626", zorder=7)
        ax.plot([p0[0]], [p0[1]], "o", color="#dc2626", ms=3, zorder=6)


def render_body_png(
    robot: RobotSpec,
    out_path: str | Path,
    *,
    arena: str | Path | ArenaSpec | None = None,
    visited: np.ndarray | None = None,
    trajectory: np.ndarray | None = None,
    title: str | None = None,
    dpi: int = 120,
) -> Path:
    """The body's top view and, with ``arena``, the arena beside it (the body at the start,
    ``visited`` cells shaded, ``trajectory`` (n, 2) drawn); returns the PNG path.

    Raises:
        ArenaSpecError: when the arena does not load.
    """
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure
    from matplotlib.patches import Polygon

    spec = load_arena(arena) if arena is not None else None
    fig = Figure(figsize=(11, 5.5) if spec is not None else (5.5, 5.5))
    FigureCanvasAgg(fig)
    ax = fig.add_subplot(1, 2 if spec is not None else 1, 1)
    view = max(robot.footprint_half_extents()) + 0.08
    draw_body(ax, robot, ray_scale=min(1.0, 0.6 * view / max(s.range for s in robot.sensors)))
    ax.set_xlim(-view, view)
    ax.set_ylim(-view, view)
    ax.set_aspect("equal")
    ax.set_xlabel("x (m), forward")
    ax.set_ylabel("y (m), left")
    L, W, _ = robot.chassis_size
    ax.set_title(f"{robot.n_wheels} wheels, {robot.n_sensors} sensors"
                 f"{', caster' if robot.caster else ''}; chassis {L * 100:.1f} x {W * 100:.1f} cm"
                 f" (rays not to scale)", fontsize=9)
    if spec is not None:
        ax2 = fig.add_subplot(1, 2, 2)
        half = spec.size / 2
        draw_floor(ax2, spec, visited)
        for _name, poly in spec.solid_footprints:
            ax2.add_patch(Polygon(poly, closed=True, facecolor="black", edgecolor="black",
                                  zorder=2))
        if trajectory is not None:
            tr = np.asarray(trajectory, dtype=float)
            ax2.plot(tr[:, 0], tr[:, 1], color="#1d4ed8", lw=1.0, zorder=3)
        s = spec.start
        draw_body(ax2, robot, (s.x, s.y, s.yaw), rays=False)
        margin = 0.05 * spec.size
        ax2.set_xlim(-half - margin, half + margin)
        ax2.set_ylim(-half - margin, half + margin)
        ax2.set_aspect("equal")
        ax2.set_xlabel("x (m)")
        cov = "" if visited is None else (f": {int(np.count_nonzero(visited))} of {spec.cells} "
                                          f"cells visited")
        ax2.set_title(f"{spec.name}{cov}", fontsize=9)
    if title:
        fig.suptitle(title, fontsize=10)
    out = Path(out_path)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=dpi, bbox_inches="tight")
    return out
