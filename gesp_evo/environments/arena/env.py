"""``ExploreArenaEnv``: the NIPES exploration task as a gymnasium environment on PyBullet.

One episode drops the robot at the arena's start pose and runs ``t_max / control_dt`` control
steps (300 for the paper's 30 s at 0.1 s). Each step applies the wheel commands, advances Bullet
``control_dt / physics_dt`` times, marks the coverage cell under the robot's root and reads the
distance sensors (docs/arena.md).

* observation: the distance readings (m), float32, in ``[0, range]``; 0 means nothing in range.
* action: one command per wheel in ``[-1, 1]``; wheel target speed = ``max_speed * action``.
* reward: the coverage gained this step, so the return equals the objective.
* info: ``objective`` (``f[t] = visited / cells``), ``visited`` (cell count), ``cells``,
  ``descriptor`` (float32 copy of the flattened grid), ``displacement`` (m the root moved in the
  floor plane this step), ``moved`` (``displacement > move_threshold``, 1 mm as in M-NIPES),
  ``position`` ((x, y) of the root), ``yaw``, ``time`` (simulated s).

Each env owns one ``BulletClient`` in DIRECT mode, so several envs coexist in one process.
``reset`` resets the physics server and builds the world and the robot again, so an episode
depends on nothing that ran before it: a given controller's episode is bit-identical whether it
is the env's first or its thousandth, whichever episodes came between, and so whatever the
worker, the number of workers or a resume. Two cheaper resets were not enough: Bullet's
``restoreState`` left solver-order differences after other steps, and removing and respawning
the robot alone left state behind (in an obstacles episode of 300 steps, a controller's episode
after another episode parted from its first one at step 78). The server reset also frees every
collision shape, so a run of thousands of episodes and bodies stays flat in memory.
``set_robot`` (or ``reset(options={"robot": spec})``) swaps in another body.
"""

from __future__ import annotations

import logging
import math
import weakref
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np

from gesp_evo.environments.arena import geometry
from gesp_evo.environments.arena.coverage import CoverageGrid
from gesp_evo.environments.arena.robot import RobotBuilder, RobotSpec
from gesp_evo.environments.arena.sensors import RaySensors
from gesp_evo.environments.arena.spec import (
    ArenaSpec,
    ArenaSpecError,
    arena_from_dict,
    load_arena,
)
from gesp_evo.environments.arena.world import build_world, yaw_of

log = logging.getLogger(__name__)


def check_start(arena: ArenaSpec, robot: RobotSpec, pose: tuple[float, float, float] | None = None
                ) -> None:
    """Reject a start pose whose robot footprint overlaps a solid or leaves the square.

    Raises:
        ArenaSpecError: naming ``start`` and the solid it hits.
    """
    x, y, yaw = pose if pose is not None else (arena.start.x, arena.start.y, arena.start.yaw)
    hx, hy = robot.footprint_half_extents()
    fp = geometry.rectangle(x, y, hx, hy, yaw)
    half = arena.size / 2
    if np.abs(fp).max() > half + 1e-9:
        raise ArenaSpecError(f"{arena.where}: start: the robot footprint at ({x}, {y}, yaw {yaw})"
                             f" reaches outside the arena (size {arena.size})")
    for name, poly in arena.solid_footprints:
        if geometry.convex_overlap(fp, poly):
            raise ArenaSpecError(f"{arena.where}: start: the robot footprint at ({x}, {y}, yaw "
                                 f"{yaw}) overlaps {name}")


def _disconnect(client: Any) -> None:
    """Disconnect a ``BulletClient`` once, and mark it so. pybullet_utils' own ``__del__``
    disconnects any client whose id is still set; for one freed while the interpreter tears its
    modules down (an env still open at exit) that call fails, and Python prints "Exception
    ignored in: BulletClient.__del__" with a TypeError."""
    if client._client >= 0:
        client.disconnect()
        client._client = -1


class ExploreArenaEnv(gym.Env):
    """Coverage exploration with a wheeled robot in a YAML-defined arena.

    Args:
        arena: a shipped arena name (``"obstacles"``, ``"hard_race"``, ...), a path to a YAML
            file, or an ``ArenaSpec``.
        robot: a ``RobotSpec`` (or its ``to_dict()`` form); the default four-wheel, two-sensor
            robot when None.
        render_mode: None or ``"rgb_array"`` (TinyRenderer, CPU).
        t_max: episode length in simulated seconds, overriding the arena's.
        physics_dt: Bullet step in seconds, overriding the arena's.
        solver_iterations: Bullet solver iterations, overriding the arena's (more iterations
            hold velocity-controlled wheels still more exactly; evolved bodies need about 30).
        move_threshold: displacement per control step (m) above which ``info["moved"]`` is True.
        render_size: (width, height) of ``render()`` frames.

    Raises:
        ArenaSpecError: for a bad arena or a start pose inside a solid, before any PyBullet
            connection is made.
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 10}

    def __init__(
        self,
        arena: str | Path | ArenaSpec = "obstacles",
        robot: RobotSpec | dict[str, Any] | None = None,
        render_mode: str | None = None,
        *,
        t_max: float | None = None,
        physics_dt: float | None = None,
        solver_iterations: int | None = None,
        move_threshold: float = 0.001,
        render_size: tuple[int, int] = (320, 240),
    ) -> None:
        super().__init__()
        self._p: Any = None
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode must be None or 'rgb_array', got {render_mode!r}")
        spec = load_arena(arena)
        overrides: dict[str, Any] = {}
        if t_max is not None:
            overrides["t_max"] = t_max
        if physics_dt is not None:
            overrides["physics_dt"] = physics_dt
        if solver_iterations is not None:
            overrides["solver_iterations"] = solver_iterations
        if overrides:
            data = spec.model_dump(by_alias=True)
            data.update(overrides)
            spec = arena_from_dict(data, spec.source)
        if isinstance(robot, dict):
            robot = RobotSpec.from_dict(robot)
        self.robot_spec = robot if robot is not None else RobotSpec.default()
        check_start(spec, self.robot_spec)
        self.arena = spec
        self.render_mode = render_mode
        self.render_size = (int(render_size[0]), int(render_size[1]))
        self.move_threshold = float(move_threshold)
        self.max_steps = spec.max_steps
        self.dt = spec.control_dt
        self._substeps = spec.substeps
        self._coverage = CoverageGrid(spec.size, spec.grid)
        self._robot_sizes()
        self._connect_and_build()
        self._t = 0
        self._xy = (spec.start.x, spec.start.y)

    # ------------------------------------------------------------------ construction
    def _connect_and_build(self) -> None:
        import pybullet
        from pybullet_utils import bullet_client

        p = bullet_client.BulletClient(connection_mode=pybullet.DIRECT)
        try:
            self._build(p)
        except BaseException:
            _disconnect(p)
            raise
        self._p = p
        # an env still open at interpreter exit is disconnected before the modules are torn down
        self._close_client = weakref.finalize(self, _disconnect, p)
        # bind once: BulletClient wraps pybullet functions in a new partial on every access
        self._step_sim = p.stepSimulation
        self._motors = p.setJointMotorControlArray
        self._base_pose = p.getBasePositionAndOrientation
        self._velocity_control = pybullet.VELOCITY_CONTROL

    def _build(self, p: Any, pose: tuple[float, float, float] | None = None) -> None:
        """The static world, then the robot at ``pose`` (default: the arena's start), spawned
        last, after every static body."""
        visual = self.render_mode is not None
        self.world_ids = build_world(p, self.arena, visual=visual)
        s = self.arena.start
        self._builder = RobotBuilder(p, self.robot_spec, visual=visual)
        self._wheels = self._builder.wheels
        self._body = self._builder.spawn(pose if pose is not None else (s.x, s.y, s.yaw))
        self._sensors = RaySensors(p, self._body, self.robot_spec.sensors)

    def _robot_sizes(self) -> None:
        """Spaces and motor limits of the current ``robot_spec``."""
        n_s = self.robot_spec.n_sensors
        max_range = max((s.range for s in self.robot_spec.sensors), default=1.0)
        self.observation_space = gym.spaces.Box(0.0, max_range, shape=(n_s,), dtype=np.float32)
        self.action_space = gym.spaces.Box(-1.0, 1.0, shape=(self.robot_spec.n_wheels,),
                                           dtype=np.float32)
        self._max_speed = np.array([w.max_speed for w in self.robot_spec.wheels])
        self._forces = [w.max_torque for w in self.robot_spec.wheels]

    def set_robot(self, robot: RobotSpec | dict[str, Any]) -> None:
        """Swap in another body (a nested run's next one); ``reset`` then starts its episode.

        The physics server is reset and the world rebuilt with the new body, exactly as a fresh
        env would build it: nothing of the old body stays in the server, and an episode of the
        new body is bit-identical to one in a fresh env. The same spec again is a no-op.

        Raises:
            ArenaSpecError: the body does not fit at the start pose (nothing is changed).
        """
        if self._p is None:
            raise RuntimeError("the environment is closed")
        if isinstance(robot, dict):
            robot = RobotSpec.from_dict(robot)
        if robot == self.robot_spec:
            return
        check_start(self.arena, robot)
        self.robot_spec = robot
        self._robot_sizes()
        self._p.resetSimulation()
        self._build(self._p)

    # ------------------------------------------------------------------ gymnasium API
    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None
              ) -> tuple[np.ndarray, dict[str, Any]]:
        """Put the robot back at the start (or at ``options["start"] = (x, y, yaw)``), after
        swapping in ``options["robot"]`` (a ``RobotSpec`` or its dict) when given.

        The task has no randomness; ``seed`` only seeds ``self.np_random`` as gymnasium asks.
        """
        super().reset(seed=seed)
        if self._p is None:
            raise RuntimeError("the environment is closed")
        if options and options.get("robot") is not None:
            self.set_robot(options["robot"])
        s = self.arena.start
        pose = (s.x, s.y, s.yaw)
        if options and options.get("start") is not None:
            pose = tuple(float(v) for v in options["start"])  # type: ignore[assignment]
            check_start(self.arena, self.robot_spec, pose)
        self._p.resetSimulation()  # the episode depends on nothing before it (module docstring)
        self._build(self._p, pose)
        self._coverage.reset()
        self._t = 0
        pos, orn = self._base_pose(self._body)
        self._xy = (pos[0], pos[1])
        obs = self._sensors.read()
        info = self._info(pos, orn, 0.0)
        return obs, info

    def step(self, action: Any) -> tuple[np.ndarray, float, bool, bool, dict[str, Any]]:
        """Drive the wheels for one control step; see the module docstring for the outputs."""
        if self._p is None:
            raise RuntimeError("the environment is closed")
        a = np.asarray(action, dtype=float).reshape(-1)
        if a.shape[0] != self._max_speed.shape[0]:
            raise ValueError(f"action must have {self._max_speed.shape[0]} entries, got {a.shape}")
        if not np.isfinite(a).all():
            raise ValueError(f"action must be finite, got {a}")
        targets = (np.clip(a, -1.0, 1.0) * self._max_speed).tolist()
        self._motors(self._body, self._wheels, self._velocity_control,
                     targetVelocities=targets, forces=self._forces)
        step = self._step_sim
        for _ in range(self._substeps):
            step()
        self._t += 1
        before = self._coverage.fraction
        pos, orn = self._base_pose(self._body)
        disp = math.hypot(pos[0] - self._xy[0], pos[1] - self._xy[1])
        self._xy = (pos[0], pos[1])
        self._coverage.visit(pos[0], pos[1])
        obs = self._sensors.read()
        info = self._info(pos, orn, disp)
        reward = info["objective"] - before
        truncated = self._t >= self.max_steps
        return obs, float(reward), False, truncated, info

    def _info(self, pos: Any, orn: Any, disp: float) -> dict[str, Any]:
        cov = self._coverage
        return {
            "objective": cov.fraction,
            "visited": cov.count,
            "cells": cov.cells,
            "descriptor": cov.descriptor(),
            "displacement": disp,
            "moved": disp > self.move_threshold,
            "position": (pos[0], pos[1]),
            "yaw": yaw_of(orn),
            "z": pos[2],
            "time": self._t * self.dt,
        }

    def render(self) -> np.ndarray | None:
        """An RGB frame (H, W, 3) uint8 of the arena seen from above and behind the start."""
        if self.render_mode != "rgb_array" or self._p is None:
            return None
        p = self._p
        w, h = self.render_size
        s = self.arena.size
        view = p.computeViewMatrix(cameraEyePosition=[0.0, -0.9 * s, 1.1 * s],
                                   cameraTargetPosition=[0.0, 0.0, 0.0],
                                   cameraUpVector=[0.0, 0.0, 1.0])
        proj = p.computeProjectionMatrixFOV(fov=60.0, aspect=w / h, nearVal=0.01, farVal=10 * s)
        img = p.getCameraImage(w, h, viewMatrix=view, projectionMatrix=proj,
                               renderer=p.ER_TINY_RENDERER)
        rgba = np.asarray(img[2], dtype=np.uint8).reshape(h, w, 4)
        return np.ascontiguousarray(rgba[:, :, :3])

    def close(self) -> None:
        """Disconnect this env's PyBullet client (idempotent)."""
        if self._p is not None:
            try:
                self._close_client()
            finally:
                self._p = None

    # ------------------------------------------------------------------ inspection helpers
    def robot_pose(self) -> tuple[float, float, float]:
        """(x, y, yaw) of the robot's root."""
        if self._p is None:
            raise RuntimeError("the environment is closed")
        pos, orn = self._base_pose(self._body)
        return pos[0], pos[1], yaw_of(orn)

    @property
    def bullet_client(self) -> Any:
        """This env's ``BulletClient`` (for tests and tools; do not share across threads)."""
        return self._p

    @property
    def visited_grid(self) -> np.ndarray:
        """Boolean (grid, grid) copy of the visited cells, indexed ``[i, j]`` (i along x)."""
        return self._coverage.as_grid()
