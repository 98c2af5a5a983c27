"""Coverage: the exploration objective (docs/arena.md, "Conventions").

The floor square is cut into ``grid`` x ``grid`` cells; every control step the cell under the
robot's root position is marked, and ``f[t] = visited / cells``. The flattened visited grid
(index ``i * grid + j``, ``i`` along x, ``j`` along y, as ARE's ``grid[i][j]``) is the behaviour
descriptor used by novelty search. Positions outside the square clamp to the border cells, as
ARE's ``8 -> 7`` clamp does.
"""

from __future__ import annotations

import math

import numpy as np


class CoverageGrid:
    """Visited cells of one episode; O(1) per update, no allocation except ``descriptor()``."""

    def __init__(self, size: float, grid: int) -> None:
        if not (size > 0) or grid < 1:
            raise ValueError(f"size must be > 0 and grid >= 1, got size={size}, grid={grid}")
        self.size = float(size)
        self.grid = int(grid)
        self.cells = self.grid * self.grid
        self._inv = self.grid / self.size
        self._half = self.size / 2
        self._visited = np.zeros(self.cells, dtype=np.uint8)
        self.count = 0

    def reset(self) -> None:
        self._visited[:] = 0
        self.count = 0

    def cell(self, x: float, y: float) -> tuple[int, int]:
        """Cell indices ``(i, j)`` of a floor point, clamped to the grid."""
        g = self.grid - 1
        i = min(max(math.floor((x + self._half) * self._inv), 0), g)
        j = min(max(math.floor((y + self._half) * self._inv), 0), g)
        return i, j

    def visit(self, x: float, y: float) -> bool:
        """Mark the cell under ``(x, y)``; True when it was new."""
        i, j = self.cell(x, y)
        k = i * self.grid + j
        if self._visited[k]:
            return False
        self._visited[k] = 1
        self.count += 1
        return True

    @property
    def fraction(self) -> float:
        """``visited / cells``, in [0, 1]."""
        return self.count / self.cells

    def descriptor(self) -> np.ndarray:
        """A float32 copy of the flattened visited grid."""
        return self._visited.astype(np.float32)

    def as_grid(self) -> np.ndarray:
        """A boolean copy of the grid, shape ``(grid, grid)``, indexed ``[i, j]``."""
        return self._visited.reshape(self.grid, self.grid).astype(bool)
