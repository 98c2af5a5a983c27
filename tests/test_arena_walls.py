"""Walls hold: random controllers never push the robot into a solid or out of the arena, and
coverage never decreases.

50 random Elman controllers per shipped arena, episodes shortened to 10 s (100 control steps)
to keep the suite fast; 10 of the 50 are scaled up so their outputs saturate and the robot rams
walls at full speed. The footprint checked is the exact top view of the default robot (chassis
rectangle plus one rectangle per wheel), allowed to sink at most 4 mm into a solid (contact
penetration), checked after every control step (the robot moves at most 3 cm per step, far less
than its length, so it cannot cross a wall between checks).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from gesp_evo.controllers.elman import Elman, elman_n_params
from gesp_evo.environments.arena import geometry
from gesp_evo.environments.arena.env import ExploreArenaEnv
from gesp_evo.environments.arena.spec import shipped_dir
from gesp_evo.evaluation import rollout
from gesp_evo.stopping import Stopper

CONFIG_DIR = shipped_dir()  # the one copy of each shipped arena (package data)
ARENA_FILES = sorted(CONFIG_DIR.glob("*.yaml"))
N_CONTROLLERS = 50
SECONDS = 10.0
PENETRATION_TOL = 0.004


def robot_parts(env: ExploreArenaEnv) -> list[tuple[float, float, float, float]]:
    """(cx, cy, hx, hy) in the chassis frame of each solid part seen from above."""
    r = env.robot_spec
    parts = [(0.0, 0.0, r.chassis_size[0] / 2, r.chassis_size[1] / 2)]
    parts += [(w.position[0], w.position[1], w.radius, w.width / 2) for w in r.wheels]
    return parts


_SOLIDS: dict[int, tuple[object, list[tuple[str, np.ndarray]], np.ndarray]] = {}


def solids(env: ExploreArenaEnv) -> tuple[list[tuple[str, np.ndarray]], np.ndarray]:
    """Solid polygons and their bounding boxes (n, 4: xmin, ymin, xmax, ymax), cached.

    The cache entry keeps the arena object alive: keyed by ``id`` alone, a freed arena's id can
    be reused by the next one, which would then be checked against the old arena's solids.
    """
    key = id(env.arena)
    if key not in _SOLIDS or _SOLIDS[key][0] is not env.arena:
        polys = list(env.arena.solid_footprints)
        boxes = np.array([[*p.min(axis=0), *p.max(axis=0)] for _, p in polys])
        _SOLIDS[key] = (env.arena, polys, boxes)
    return _SOLIDS[key][1], _SOLIDS[key][2]


def footprint_violation(env: ExploreArenaEnv, pose: tuple[float, float, float]) -> str | None:
    x, y, yaw = pose
    c, s = np.cos(yaw), np.sin(yaw)
    half = env.arena.size / 2
    if abs(x) > half or abs(y) > half:
        return f"root ({x:.3f}, {y:.3f}) outside the arena"
    hx, hy = env.robot_spec.footprint_half_extents()
    whole = geometry.rectangle(x, y, hx, hy, yaw)
    lo, hi = whole.min(axis=0) + PENETRATION_TOL, whole.max(axis=0) - PENETRATION_TOL
    polys, boxes = solids(env)
    hit = np.flatnonzero((boxes[:, 0] < hi[0]) & (boxes[:, 2] > lo[0])
                         & (boxes[:, 1] < hi[1]) & (boxes[:, 3] > lo[1]))
    near = [polys[i] for i in hit if geometry.convex_overlap(whole, polys[i][1], PENETRATION_TOL)]
    for px, py, phx, phy in robot_parts(env) if near else ():
        poly = geometry.rectangle(x + c * px - s * py, y + s * px + c * py, phx, phy, yaw)
        for name, solid in near:
            if geometry.convex_overlap(poly, solid, PENETRATION_TOL):
                return f"robot part at ({px}, {py}) inside {name} at pose {pose}"
    return None


class _Watch(Stopper):
    """Never stops; records a violation the first time one happens."""

    name = "watch"

    def __init__(self, env: ExploreArenaEnv):
        super().__init__()
        self.env = env
        self.violation: str | None = None

    def report(self, t, f, info=None):
        if self.violation is None:
            self.violation = footprint_violation(self.env, self.env.robot_pose())
            if self.violation is not None:
                self.violation = f"step {t}: {self.violation}"
        return False


@pytest.mark.slow
@pytest.mark.parametrize("path", ARENA_FILES, ids=lambda p: p.stem)
def test_walls_hold_and_coverage_monotone(path: Path, physics_dt: float | None = None):
    env = ExploreArenaEnv(path, t_max=SECONDS, physics_dt=physics_dt)
    rng = np.random.default_rng(20240611)
    n = elman_n_params()
    try:
        assert footprint_violation(env, env.robot_pose()) is None
        for k in range(N_CONTROLLERS):
            theta = rng.uniform(-1, 1, n) + rng.normal(0, 1, n)
            if k % 5 == 0:
                theta *= 4.0  # saturated outputs: full-speed rams
            watch = _Watch(env)
            ev = rollout(env, Elman(theta), watch, env.max_steps)
            assert ev.outcome == "completed", ev.error
            assert watch.violation is None, f"controller {k}: {watch.violation}"
            assert np.all(np.diff(ev.curve) >= 0), f"controller {k}: coverage decreased"
            assert ev.curve[0] > 0 and ev.fitness == ev.curve[-1]
            assert ev.descriptor.sum() == round(ev.fitness * env.arena.cells)
    finally:
        env.close()


def test_footprint_check_detects_overlap():
    """The checker itself: a pose straddling an inner wall is reported."""
    env = ExploreArenaEnv("obstacles")
    try:
        assert footprint_violation(env, (0.0, 0.0, 0.0)) is None
        assert "walls[" in footprint_violation(env, (0.375, -0.05, 0.0))
        assert "outside" in footprint_violation(env, (1.2, 0.0, 0.0))
    finally:
        env.close()


@pytest.mark.slow
def test_walls_hold_at_paper_physics_dt():
    """The paper's 0.005 s Bullet step (20 substeps per control step) holds as well."""
    env = ExploreArenaEnv("hard_race", t_max=SECONDS, physics_dt=0.005)
    rng = np.random.default_rng(5)
    try:
        assert env.arena.substeps == 20
        for k in range(10):
            theta = (rng.uniform(-1, 1, 171) + rng.normal(0, 1, 171)) * (4.0 if k % 2 else 1.0)
            watch = _Watch(env)
            ev = rollout(env, Elman(theta), watch, env.max_steps)
            assert watch.violation is None, f"controller {k}: {watch.violation}"
            assert np.all(np.diff(ev.curve) >= 0)
    finally:
        env.close()
