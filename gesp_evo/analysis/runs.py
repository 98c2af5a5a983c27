"""Load finished runs from their stores into plain arrays for the analysis.

The analysis reads only the stores: a run is found by its ``run.db`` file.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from gesp_evo.errors import StoreError
from gesp_evo.experiment.store import DB_NAME, Store
from gesp_evo.stopping import FAILED
from gesp_evo.stopping import sign as direction_sign


@dataclass
class RunData:
    """What the analysis needs of one run."""

    path: Path
    name: str
    seed: int
    labels: dict[str, str]
    direction: str
    t_max: int
    budget_steps: int | None
    status: str
    cum_steps: np.ndarray  # after each evaluation
    fitness: np.ndarray
    steps: np.ndarray
    eligible: np.ndarray
    outcome: np.ndarray
    reeval_final: list[float] = field(default_factory=list)
    reeval_generation: list[tuple[int, float]] = field(default_factory=list)
    generation: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=np.int64))
    #: wall seconds of the evaluations so far, after each evaluation (rollout time summed: the
    #: compute, not the elapsed time of a parallel run)
    cum_wall: np.ndarray = field(default_factory=lambda: np.zeros(0))
    #: the run's config as written (before validation), for the report
    config: dict[str, Any] = field(default_factory=dict)
    #: speculative parallel runs (``executor.speculative``): steps simulated beyond the ones the
    #: sequential run simulates (cut tails and re-runs), which the budget does not count
    speculative_steps: int = 0

    @property
    def sign(self) -> float:
        return direction_sign(self.direction)

    @property
    def usable(self) -> np.ndarray:
        """Per evaluation, whether it may be the run's best (``gesp_evo.stopping.usable`` over
        the arrays: eligible, not failed, a finite fitness)."""
        return self.eligible & (self.outcome != FAILED) & np.isfinite(self.fitness)

    def best_so_far(self) -> np.ndarray:
        """Best eligible fitness after each evaluation (NaN before the first eligible one)."""
        vals = np.where(self.usable, self.sign * self.fitness, -np.inf)
        best = np.maximum.accumulate(vals) if len(vals) else vals
        out = self.sign * best
        out[~np.isfinite(best)] = np.nan
        return out

    def best_at(self, steps_grid: np.ndarray) -> np.ndarray:
        """Best eligible fitness once ``steps_grid[k]`` simulated steps had been spent."""
        return _on_grid(self.best_so_far(), self.cum_steps, steps_grid)

    def best_at_wall(self, seconds_grid: np.ndarray) -> np.ndarray:
        """Best eligible fitness once ``seconds_grid[k]`` evaluation wall seconds were spent."""
        return _on_grid(self.best_so_far(), self.cum_wall, seconds_grid)

    @property
    def task_type(self) -> str:
        return str((self.config.get("task") or {}).get("type", "?"))

    def reeval_best_at(self, steps_grid: np.ndarray) -> np.ndarray:
        """Best no-stopping re-evaluation of a generation's best, once ``steps_grid[k]`` training
        steps had been spent (the re-evaluation counts when its generation is complete)."""
        out = np.full(len(steps_grid), np.nan)
        if not self.reeval_generation:
            return out
        ends: dict[int, int] = {}
        for g, c in zip(self.generation, self.cum_steps, strict=True):
            ends[int(g)] = int(c)
        pts = sorted((ends[g], self.sign * f) for g, f in self.reeval_generation
                     if g in ends and np.isfinite(f))
        if not pts:
            return out
        at = np.array([p[0] for p in pts])
        best = self.sign * np.maximum.accumulate(np.array([p[1] for p in pts]))
        idx = np.searchsorted(at, steps_grid, side="right") - 1
        out[idx >= 0] = best[idx[idx >= 0]]
        return out

    def evaluations_within(self, steps: float) -> int:
        """How many evaluations finished within ``steps`` simulated steps."""
        return int(np.searchsorted(self.cum_steps, steps, side="right"))

    def final_best(self, steps: float | None = None) -> float:
        limit = self.cum_steps[-1] if steps is None else steps
        v = self.best_at(np.array([limit]))[0]
        return float(v)


def _on_grid(values: np.ndarray, spent: np.ndarray, grid: np.ndarray) -> np.ndarray:
    """``values`` (one per evaluation) as they stood once ``grid[k]`` of ``spent`` (cumulative,
    one per evaluation) had been spent (NaN before the first evaluation)."""
    idx = np.searchsorted(spent, grid, side="right") - 1
    out = np.full(len(grid), np.nan)
    ok = idx >= 0
    out[ok] = values[idx[ok]]
    return out


def find_stores(paths: list[str | Path]) -> list[Path]:
    """Every run store under the given files/directories."""
    found: list[Path] = []
    for p in map(Path, paths):
        if p.is_file() and p.name == DB_NAME:
            found.append(p)
        elif p.is_dir():
            found.extend(sorted(p.rglob(DB_NAME)))
        else:
            raise StoreError(f"no run store at {p}")
    if not found:
        raise StoreError(f"no run stores ({DB_NAME}) found under {', '.join(map(str, paths))}")
    return found


def load_run(path: Path) -> RunData:
    with Store.open(path) as store:
        meta = store.run_meta()
        cols = store.evaluations()
        finals = [r.fitness for r in store.reevaluations("final")]
        gens = [(r.generation, r.fitness) for r in store.reevaluations("generation_best")]
    return RunData(
        path=path.parent, name=meta.name, seed=meta.seed, labels=meta.labels,
        direction=meta.direction, t_max=meta.t_max, budget_steps=meta.budget_steps,
        status=meta.status, cum_steps=cols.cum_steps, fitness=cols.fitness,
        steps=cols.steps, eligible=cols.eligible.astype(bool), outcome=cols.outcome,
        reeval_final=[f for f in finals if math.isfinite(f)], reeval_generation=gens,
        generation=cols.generation, cum_wall=np.cumsum(cols.wall_seconds),
        config=meta.raw_config, speculative_steps=meta.speculative_steps,
    )


def load_runs(paths: list[str | Path]) -> list[RunData]:
    return [load_run(p) for p in find_stores(paths)]
