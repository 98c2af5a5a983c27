"""Top-down pictures of arenas (matplotlib, no simulator): walls, obstacles, the coverage grid,
the start pose, and optionally a trajectory and the visited cells.

Used by ``gesp-evo arena show FILE.yaml`` (or a shipped name) to check a new arena by eye
before running anything.
Uses matplotlib's object API with the Agg canvas (no pyplot state), so it is safe in workers.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import numpy as np

from gesp_evo.environments.arena.robot import RobotSpec
from gesp_evo.environments.arena.spec import ArenaSpec, load_arena


def draw_floor(ax: Any, spec: ArenaSpec, visited: Any = None) -> None:
    """The arena's floor on a matplotlib axis: the coverage grid, and the visited cells (a
    flat array of grid x grid flags, x-major) shaded."""
    from matplotlib.patches import Rectangle

    half, cell = spec.size / 2, spec.cell_size
    if visited is not None:
        v = np.asarray(visited).reshape(spec.grid, spec.grid)
        for i, j in zip(*np.nonzero(v), strict=True):
            ax.add_patch(Rectangle((-half + i * cell, -half + j * cell), cell, cell,
                                   facecolor="#b7e4c7", edgecolor="none", zorder=0))
    for k in range(spec.grid + 1):
        c = -half + k * cell
        ax.plot([c, c], [-half, half], color="#dddddd", lw=0.6, zorder=1)
        ax.plot([-half, half], [c, c], color="#dddddd", lw=0.6, zorder=1)

def render_arena_png(
    arena: str | Path | ArenaSpec,
    out_path: str | Path,
    trajectory: np.ndarray | None = None,
    *,
    visited: np.ndarray | None = None,
    robot: RobotSpec | None = None,
    title: str | None = None,
    dpi: int = 120,
) -> Path:
    """Draw ``arena`` from above and save it as a PNG at ``out_path``; returns the path.

    Args:
        arena: shipped name, YAML path or ``ArenaSpec``.
        out_path: where to write the PNG (parent folders are created).
        trajectory: optional (n, 2) or (n, 3) array of root positions (x, y[, yaw]) to draw.
        visited: optional visited cells, (grid, grid) indexed ``[i, j]`` or the flat
            descriptor (``i * grid + j``), shaded.
        robot: robot whose footprint is drawn at the start pose (default robot when None).
        title: figure title (defaults to the arena name and its file).
        dpi: resolution.

    Raises:
        ArenaSpecError: when the arena does not load.
    """
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure
    from matplotlib.patches import Circle, Polygon

    spec = load_arena(arena)
    robot = robot if robot is not None else RobotSpec.default()
    half = spec.size / 2
    fig = Figure(figsize=(6, 6))
    FigureCanvasAgg(fig)
    ax = fig.add_subplot(1, 1, 1)
    draw_floor(ax, spec, visited)
    for w in spec.walls:
        ax.add_patch(Polygon(w.footprint(), closed=True, facecolor="black", edgecolor="black",
                             lw=1.2, zorder=3))
    for o in spec.obstacles:
        if o.type == "cylinder":
            ax.add_patch(Circle(o.position, o.radius, facecolor="#e07a3f", edgecolor="black",
                                lw=0.6, zorder=3))
        else:
            ax.add_patch(Polygon(o.footprint(), closed=True, facecolor="#e07a3f",
                                 edgecolor="black", lw=0.6, zorder=3))
    s = spec.start
    hx, hy = robot.footprint_half_extents()
    from gesp_evo.environments.arena.geometry import rectangle

    ax.add_patch(Polygon(rectangle(s.x, s.y, hx, hy, s.yaw), closed=True, facecolor="none",
                         edgecolor="#2d6a4f", lw=1.0, ls="--", zorder=4))
    ax.annotate("", xy=(s.x + 0.15 * math.cos(s.yaw), s.y + 0.15 * math.sin(s.yaw)),
                xytext=(s.x, s.y), arrowprops={"arrowstyle": "->", "color": "#2d6a4f"}, zorder=5)
    ax.plot([s.x], [s.y], "o", color="#2d6a4f", ms=6, zorder=5)
    if trajectory is not None:
        tr = np.asarray(trajectory, dtype=float)
        if tr.ndim != 2 or tr.shape[1] < 2:
            raise ValueError(f"trajectory must be (n, 2) or (n, 3), got shape {tr.shape}")
        ax.plot(tr[:, 0], tr[:, 1], color="#1d4ed8", lw=1.2, zorder=6)
        ax.plot(tr[-1:, 0], tr[-1:, 1], "s", color="#1d4ed8", ms=5, zorder=6)
    margin = 0.05 * spec.size
    ax.set_xlim(-half - margin, half + margin)
    ax.set_ylim(-half - margin, half + margin)
    ax.set_aspect("equal")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    where = f" ({spec.source.name})" if spec.source is not None else ""
    ax.set_title(title if title is not None else f"{spec.name}{where}: {spec.grid}x{spec.grid} "
                 f"cells, t_max {spec.t_max:g} s")
    out = Path(out_path)
    out.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, dpi=dpi, bbox_inches="tight")
    return out
