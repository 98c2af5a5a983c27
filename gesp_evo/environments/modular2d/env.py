"""``Modular2DEnv``: the 2D modular-creature world (a pymunk rebuild of gym_rem2D).

One episode drops a creature built from a :class:`BodySpec` at (5, 7) onto a terrain and runs
one 1/50 s physics step per ``env.step``. Before each step every oscillator advances once and
sets its joints' motor speeds through the original P-servo; after it, ``info["objective"]`` is
the root module's x (docs/modular2d.md). The wall of death is *not* here: it is a stopper
(``ProgressRate(0.04)``) so every stopping rule sees the same world.

Modes:
    ``mode="train"`` (default): ``t_max`` 4800 frames; the episode terminates when the root's
    x < 0, as the original's did, and that frame's objective is the last positive x, not the
    negative one: the original kept its fitness at the last frame whose x was positive (its
    reward on the kill frame was a -99 flag that never overwrote it). ``info["root_x"]`` then
    carries the negative x. ``mode="test"``: the re-evaluation of the original, 10000 frames and
    no kill; there the final x is the result and may be negative.

Control:
    ``control="open_loop"`` (default): the body's oscillators drive the joints; the action is
    ignored and the observation is the constant 0 (as in the original), so a step does no
    Python work beyond the servo loop. ``control="closed_loop"``: the action is the vector of
    joint targets (rad, relative to the attach pose) and the observation is the joint angles
    followed by the joint speeds, for learned controllers.

Hot loop: the servo drivers (:mod:`servo`) run each frame in the compiled ``_servo.c`` when
the install built it (``Modular2DEnv.use_compiled``), else in Python, with the same results. An
open-loop body's rollout takes even the Python of ``env.step`` out: after the first frame,
``run_frames`` runs its frames in chunks in the same C code, and the rollout only hands each
frame's objective to the stopper.

Step order: Box2D solves velocities and then moves bodies, while Chipmunk moves bodies with
the previous velocities first and then solves. Both detect contacts at the same positions, so
the schemes are the same, but right after ``space.step`` a Chipmunk body is one position update
behind what Box2D would report. The world therefore reads every position one update ahead
(``x + vx*dt``, ``angle + w*dt``, the values the next step starts from): the objective, the
joint angles fed to the servo and the observations are the ones the original would have seen.

Where large creatures parted from the original (landings, joint limits, solver convergence,
sub-stepping, sleeping), what was measured and what the world does about it: docs/modular2d.md,
"Where large creatures parted from the original: the research log".
"""

from __future__ import annotations

import math
from dataclasses import replace
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import pymunk
from gymnasium import spaces

from gesp_evo.environments.modular2d.body import BodySpec, Oscillator, coerce_body
from gesp_evo.environments.modular2d.builder import BuiltBody, PhysicsParams, build_body, make_space
from gesp_evo.environments.modular2d.chipmunk import COMPILED, GET_POS, GET_VEL, RAW, ahead
from gesp_evo.environments.modular2d.ground import StaticGround, add_ground
from gesp_evo.environments.modular2d.oscillator import OscillatorBank
from gesp_evo.environments.modular2d.servo import ServoDrivers
from gesp_evo.environments.modular2d.terrain import Terrain, load_terrain

#: True when this install carries the compiled servo loop (see :mod:`chipmunk`).
COMPILED_LOOP: bool = COMPILED
#: Observation bounds in closed loop: joint angles (rad, limits are +-pi/2) and joint speeds
#: (rad/s; the servo asks for at most ~9); values beyond are clipped.
OBS_MAX_ANGLE = math.pi
OBS_MAX_SPEED = 100.0
TRAIN_T_MAX = 4800
TEST_T_MAX = 10000
MODES = ("train", "test")
CONTROLS = ("open_loop", "closed_loop")


#: what an open-loop step with the compiled loop passes as joint targets (it reads none)
_NO_TARGETS: list[float] = []


class Modular2DEnv(ServoDrivers, gym.Env):
    """The 2D modular-creature world as a gymnasium environment (see the module docstring)."""

    metadata = {"render_modes": ["rgb_array"], "render_fps": 50}
    #: From this many joints on, the servo runs vectorised with numpy on one batched read of
    #: all bodies (cheaper than per-body C calls for big bodies; the same arithmetic, so the
    #: results are bit-identical either way).
    VECTOR_MIN_JOINTS = 30
    #: Run oscillators, servo and physics step in the compiled loop (``_servo.c``) when it is
    #: built. Same arithmetic in the same order, so the curves are bit-identical to the Python
    #: loop; False forces the Python loop (tests compare the two).
    use_compiled = True
    #: ``run_frames`` may run open-loop frames in one compiled call (False: it declines, and
    #: rollouts step frame by frame; the tests compare the two)
    run_in_chunks = True
    #: module-frames per chunk of ``run_frames`` while a stopper may end the evaluation
    CHUNK_MODULE_FRAMES = 16
    #: Build the ground once per env and move it into each episode's fresh space (False: build
    #: it anew every reset; the trajectories are the same, tests compare the two).
    reuse_ground = True

    def __init__(
        self,
        body: BodySpec | dict | str | Path | None = None,
        terrain: str | Path | Terrain | dict = "rough_seed4",
        *,
        mode: str = "train",
        t_max: int | None = None,
        control: str = "open_loop",
        render_mode: str | None = None,
        physics: PhysicsParams | None = None,
        iterations: int | None = None,
        render_size: tuple[int, int] = (640, 360),
    ) -> None:
        """Create the world.

        Args:
            body: the creature (None: :func:`default_body`).
            terrain: a shipped terrain name (``gesp_evo/data/terrains``; default the paper's), a YAML
                path, a config mapping or a :class:`Terrain`.
            mode: ``"train"`` (x < 0 ends the episode) or ``"test"`` (no kill).
            t_max: frames per episode before truncation (default 4800 train, 10000 test).
            control: ``"open_loop"`` (the body's oscillators) or ``"closed_loop"``.
            render_mode: None or ``"rgb_array"`` (drawn with PIL, headless).
            physics: simulation constants; ``iterations`` overrides only the solver iterations.
            render_size: (width, height) of rendered frames in pixels.
        """
        if mode not in MODES:
            raise ValueError(f"mode must be one of {MODES}, got {mode!r}")
        if control not in CONTROLS:
            raise ValueError(f"control must be one of {CONTROLS}, got {control!r}")
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(f"render_mode must be None or 'rgb_array', got {render_mode!r}")
        self.mode = mode
        self.control = control
        self._open = control == "open_loop"
        self.render_mode = render_mode
        self.render_size = render_size
        self.t_max = int(t_max) if t_max is not None else (
            TRAIN_T_MAX if mode == "train" else TEST_T_MAX
        )
        if self.t_max < 1:
            raise ValueError(f"t_max must be >= 1, got {t_max}")
        params = physics or PhysicsParams()
        if iterations is not None:  # a fixed count, whatever the body's size
            params = replace(params, iterations=int(iterations), iterations_per_joint=0.0,
                             substeps=1)
        if params.iterations < 1:
            raise ValueError(f"iterations must be >= 1, got {params.iterations}")
        self.params = params
        self.terrain = load_terrain(terrain)
        self._static: StaticGround | None = None
        self.space: pymunk.Space | None = None
        self.built: BuiltBody | None = None
        self._t = 0
        self._x = math.nan
        self.set_body(body)

    # -- body ----------------------------------------------------------------------------------
    def set_body(self, body: BodySpec | dict | str | Path | None) -> None:
        """Use another creature from the next ``reset`` on (one env can evaluate many bodies).

        In closed-loop mode the action and observation spaces follow the new joint count.
        """
        self.body = coerce_body(body)
        if self.control == "open_loop":
            if not isinstance(getattr(self, "action_space", None), spaces.Discrete):  # once
                self.action_space = spaces.Discrete(1)
                self.observation_space = spaces.Discrete(1)
        else:
            n = self._count_joints(self.body)
            self.action_space = spaces.Box(-math.pi, math.pi, (n,), dtype=np.float32)
            high = np.array([OBS_MAX_ANGLE] * n + [OBS_MAX_SPEED] * n, dtype=np.float32)
            self.observation_space = spaces.Box(-high, high, dtype=np.float32)
            self._obs_high = high
        self._drop_world()  # the old creature's world is not stepped again

    def _count_joints(self, spec: BodySpec) -> int:
        return body_counts(spec, self.params)["n_joints"]

    def body_counts(self) -> dict[str, int]:
        """Tree nodes, built bodies and joints of the current body (after pruning)."""
        return body_counts(self.body, self.params)

    # -- gymnasium API -------------------------------------------------------------------------
    def reset(
        self, *, seed: int | None = None, options: dict[str, Any] | None = None
    ) -> tuple[Any, dict[str, Any]]:
        """Build a fresh world (the world is deterministic; ``seed`` changes nothing in it).

        ``options={"body": ...}`` swaps the creature first (see :meth:`set_body`).
        """
        super().reset(seed=seed)
        if options and "body" in options:
            self.set_body(options["body"])
        self._drop_world()
        built = self._build_world()
        used = [j.oscillator for j in built.joints]
        oscillators = tuple(self.body.oscillators)
        if len(oscillators) <= max(used, default=0):  # a body without oscillators: idle joints
            oscillators += (Oscillator(),) * (max(used, default=0) + 1 - len(oscillators))
        self._bank = OscillatorBank(oscillators, used)
        self._t = 0
        root = built.root
        self._x = float(root.position.x)  # at rest at spawn, so no look-ahead needed
        # the original's fitness: 0 until a frame's x is positive, then the last positive x
        self._last_positive = self._x if self._x > 0.0 else 0.0
        self._first_step = True
        self._kill = self.mode == "train"
        self._setup_drivers(oscillators)
        return self._observe(), {"objective": self._x}

    def _build_world(self) -> BuiltBody:
        """A fresh space with the ground and the creature, its solver schedule set."""
        space, boost = make_space(self.params)
        self._boost = boost
        if self.reuse_ground:
            if self._static is None or self._static.terrain is not self.terrain:
                self._static = StaticGround(self.terrain, self.params)
            self._static.move_to(space)
        else:
            add_ground(space, self.terrain, self.params)
        built = build_body(space, self.body, self.params, self.terrain.friction)
        substeps, iters = self.params.solver_schedule(len(built.joints))
        self._substeps = substeps
        self._iterations = iters
        space.iterations = iters
        if not built.joints and self.params.lone_sleep_time > 0.0:  # a lone module may sleep
            space.sleep_time_threshold = self.params.lone_sleep_time
            space.idle_speed_threshold = self.params.lone_sleep_speed
        if boost is not None:
            boost.base = iters
            boost.high = max(boost.high, iters)
        self.space = space
        self.built = built
        return built

    def _observe(self) -> Any:
        if self.control == "open_loop":
            return 0
        assert self.built is not None  # step() checked it
        bodies = self.built.bodies
        n = len(self.built.joints)
        obs = np.empty(2 * n, dtype=np.float32)
        for k, j in enumerate(self.built.joints):
            p, c = bodies[j.parent], bodies[j.child]
            obs[k] = ahead(c, self._dt) - ahead(p, self._dt) - j.ref
            obs[n + k] = c.angular_velocity - p.angular_velocity
        return np.clip(obs, -self._obs_high, self._obs_high, out=obs)

    def step(self, action: Any) -> tuple[Any, float, bool, bool, dict[str, Any]]:
        built = self.built
        if built is None:
            raise RuntimeError("call reset() before step()")
        t = self._t + 1
        self._t = t
        open_loop = self._open
        servo = self._servo
        if open_loop:
            targets: list[float] = _NO_TARGETS if servo is not None else self._bank.step()
        else:
            targets = np.asarray(action, dtype=np.float64).reshape(-1).tolist()
            if len(targets) != len(self._jtab):
                raise ValueError(f"expected {len(self._jtab)} joint targets, got {len(targets)}")
        jtab = self._jtab
        gain = self._gain
        boost = self._boost
        if servo is not None and not self._first_step:
            x = servo.frame() if open_loop else servo.frame_with(targets)
            if boost is not None and boost.boosted:
                boost.restore()
        elif RAW and not self._first_step:
            if self._vec:
                self._drive_vectorised(targets, gain)
            elif jtab:
                self._drive_per_body(jtab, targets, gain)
            self._physics(boost, False)
            x = GET_POS(self._hroot).x + GET_VEL(self._hroot).x * self._dt
        else:
            if servo is None:
                self._slow_drive(jtab, targets, gain)
            elif open_loop:
                servo.drive()
            else:
                servo.drive_with(targets)
            self._physics(boost, True)
            self._first_step = False
            root = built.root
            x = root.position.x + root.velocity.x * self._dt
        self._x = x
        obs = 0 if open_loop else self._observe()
        if x - x != 0.0:  # NaN or inf: the simulation broke; rollout records it as failed
            return obs, math.nan, True, False, {"objective": math.nan, "failed": True}
        if x > 0.0:
            self._last_positive = x
        elif self._kill and x < 0.0:  # the kill frame keeps the last positive x (see "Modes")
            f = self._last_positive
            return obs, f, True, t >= self.t_max, {"objective": f, "root_x": x}
        return obs, x, False, t >= self.t_max, {"objective": x}

    def run_frames(self, n: int, stopper: bool = True) -> tuple[list[float], int] | None:
        """Up to ``n`` open-loop frames in one call of the compiled loop: the objective after
        each, as ``step`` reports it, and how the last one ended (0: normally, 1: the
        simulation broke, its objective NaN, 2: the kill frame, its objective the last
        positive x). None when this episode cannot (closed loop, the Python loop, before the
        first step, or ``run_in_chunks`` off): step frame by frame then.

        ``stopper``: a stopper may end the evaluation at any frame, and the frames of a chunk
        after its stop are simulated for nothing; the chunk is then ``CHUNK_MODULE_FRAMES``
        module-frames long (16 frames of a lone module, 2 of 8 modules, 1 from 9 on),
        so the waste stays below what the chunk saves.

        Why: for a small body the frame's physics costs about as much as one pass through
        ``step`` and a rollout's loop in Python; a caller that only needs the objectives
        (``rollout`` with an open-loop body) gets the same frames, bit for bit, for a fraction
        of that. The frames are the ones ``step`` would run, in the same C code.
        """
        servo = self._servo
        if (servo is None or not self._open or self._first_step or not self.run_in_chunks
                or n < 1):
            return None
        if stopper:
            n = min(n, max(1, self.CHUNK_MODULE_FRAMES // len(self._hbodies)))
        fs, last = servo.frames(n, self._kill, self._boost)
        self._t += len(fs)
        x = fs[-1]
        self._x = x
        if last == last:  # a frame of the chunk was above 0
            self._last_positive = last
        if x - x != 0.0:
            fs[-1] = math.nan
            return fs, 1
        if self._kill and x < 0.0:
            fs[-1] = self._last_positive
            return fs, 2
        return fs, 0

    def render(self) -> np.ndarray | None:
        if self.render_mode != "rgb_array":
            return None
        from gesp_evo.environments.modular2d.render import draw_frame

        if self.built is None:
            self.reset()
        assert self.built is not None  # reset() built it
        return draw_frame(self.built, self.terrain, size=self.render_size)

    def close(self) -> None:
        self._drop_world()

    def _drop_world(self) -> None:
        """Empty the current space of the creature and the ground, then let it go.

        Why: the space is freed by the garbage collector, in whichever thread collects, while
        this thread frees the creature (see :meth:`BuiltBody.take_out_of`); an empty space
        makes that safe, so worlds in different threads cannot abort each other."""
        if self.space is not None and self.built is not None:
            self.built.take_out_of(self.space)
        if self._static is not None:
            self._static.release()
        self._servo = None
        self.space = None
        self.built = None

    # -- cheap accessors for rollouts, renderers and tests ------------------------------------
    @property
    def frame(self) -> int:
        """Frames simulated since the last reset."""
        return self._t

    @property
    def root_x(self) -> float:
        """The objective: x of the root module's centre after the last step."""
        return self._x

    def joint_angles(self) -> np.ndarray:
        """Joint angles relative to the attach pose (rad), in joint order."""
        if self.built is None:
            raise RuntimeError("call reset() before joint_angles()")
        b = self.built.bodies
        dt = self._dt
        return np.array(
            [ahead(b[j.child], dt) - ahead(b[j.parent], dt) - j.ref for j in self.built.joints]
        )

    def body_states(self) -> np.ndarray:
        """(n_bodies, 6) array: x, y, angle, vx, vy, angular velocity of every built body."""
        if self.built is None:
            raise RuntimeError("call reset() before body_states()")
        return np.array(
            [
                (b.position.x, b.position.y, b.angle, b.velocity.x, b.velocity.y,
                 b.angular_velocity)
                for b in self.built.bodies
            ]
        )


def body_counts(spec: BodySpec, params: PhysicsParams | None = None) -> dict[str, int]:
    """How many tree nodes, built bodies and joints ``spec`` gives after build-time pruning.

    Builds the creature in a scratch space without ground, so it costs a fraction of a
    millisecond; the counts match the reference CSV's ``n_tree_nodes, n_bodies, n_joints``.
    """
    params = params or PhysicsParams()
    space, _ = make_space(params)
    built = build_body(space, spec, params, 2.5)
    built.take_out_of(space)  # before the space is dropped (see BuiltBody.take_out_of)
    return built.counts()

