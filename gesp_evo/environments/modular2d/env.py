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

Hot loop: per frame the oscillators advance, the servo reads every body's angle and sets every
joint's motor rate, Chipmunk steps and the landing pass runs. Done from Python that costs as
much as the physics step itself, so it runs in the compiled ``_servo.c`` when the install built
it (``Modular2DEnv.use_compiled``), leaving a few us of Python per frame (env.step, wrappers,
rollout). An open-loop body's rollout takes even that out: after the first frame,
``run_frames`` runs its frames in chunks in the same C code, and the rollout only hands each
frame's objective to the stopper. The Python loops below remain as the fallback and as the
reference the tests hold the compiled loop to, bit for bit.

Step order: Box2D solves velocities and then moves bodies, while Chipmunk moves bodies with
the previous velocities first and then solves. Both detect contacts at the same positions, so
the schemes are the same, but right after ``space.step`` a Chipmunk body is one position update
behind what Box2D would report. The world therefore reads every position one update ahead
(``x + vx*dt``, ``angle + w*dt``, the values the next step starts from): the objective, the
joint angles fed to the servo and the observations are the ones the original would have seen.

Where large creatures parted from the original, and what the world does about it (each cause
has its scene in ``tests/test_modular2d_fidelity.py``, with Box2D 2.3.10's numbers):

- Landings. Box2D's continuous collision stops a module that would sink more than three linear
  slops into the ground at its time of impact and solves its contacts there; Chipmunk let it
  sink (a dropped box 0.04 m deeper than in Box2D) and solved the contact at that pose, so
  every creature already parted from the original in the frame it landed. The landing pass of
  :mod:`landing` (``PhysicsParams.continuous_landing``) rebuilds Box2D's pass.
- Joint limits. Box2D stops a joint only once it is at or past a limit and pulls it back only
  beyond 2 deg (its angular slop), with no velocity; Chipmunk's limit pushed joints back to the
  limit with velocity, and the speculative cap this world had instead stopped them exactly on
  it. A creature lying on its limits then rocked on one corner and crept (robots of 30+ bodies
  slid off the terrain backwards at up to 2 m/s where the original's rest). The servo now
  clamps the motor the way Box2D's limit acts (``speculative_limits`` with ``limit_slop``),
  and Chipmunk's own limit sits at the slop's edge for loads beyond the motor's torque.
- Solver convergence. Box2D ran 180 velocity + 60 position iterations: converged. Gauss-Seidel
  needs more sweeps the more joints it couples; at a fixed 30 the joint motors of a 30-module
  creature miss their rates by 0.5 rad/s RMS, and large creatures creep off the terrain: of the
  original's initial-population robots with 16-30 / 31+ modules, 27% / 39% end early (x < 0)
  where the original's 14% / 13% did. So iterations scale with the joint count
  (``iterations_per_joint = 4``, at least 30, at most Box2D's 180: 36 for 10 modules), which
  keeps a random body's state within ~0.15-0.25 m of the converged run at every size. Lower
  rates were measured on the 600 robots of ``benchmarks/reference_robots.py`` and on the
  resting scenes of ``tests/test_modular2d_fidelity.py``: 2 per joint keeps the population
  checks (early ends 15.5% / 10.4%, KS p >= 0.26 in every bin) at half the frame cost of 30-40
  modules, but creatures lying on their limits creep again (robot 6/13 moves 1.9 m where the
  original's moves 0.2 m); at 3 per joint the population checks match 4 per joint's and 6/13
  moves 0.17 m (0.007 m at 4 per joint), past the scene's 0.05 m bound; 1.5 per joint fails
  the early-end share (25% / 22%). The resting scenes are what binds.
- Sub-stepping (measured, off by default): ``substeps`` Chipmunk steps of ``dt / substeps``
  per frame with ``substep_iterations`` each, the servo's rates held over the frame (as the
  original holds its commands), from ``substep_min_joints`` joints on. Each Chipmunk step pays
  collision detection and constraint set-up again (about a third of a us per module), and at
  equal sweeps per frame sub-steps converged no better here: 2 x 15 fails the early-end check
  (25% / 33%) and costs about what 1 x 50 does. Reversing the pivots' solve order, or a second,
  reversed pivot sweep per iteration, did not help either.
- An exact joint solve (measured on a prototype, not kept). Every pivot, motor and limit of
  the creature was solved at once per iteration by a linear-time factorisation of the joint
  tree (Baraff 1996). The motors at their torque cap and the limits were handled as an
  active set. It ran inside Chipmunk's step, with the contacts left to Chipmunk. A frame of
  a 37-module robot then cost a quarter at 10 iterations, but the robots lying on their
  limits crept 1.2-1.8 m, and 6/13 still crept 1.3 m at 150 iterations. Per iteration, the
  tree solve cost twice a Gauss-Seidel sweep. Giving the ground contacts the articulated
  effective mass in Chipmunk's one-contact-at-a-time pass diverged: several modules' contacts
  each pushed the whole creature. What binds is the contacts of a many-module body. Box2D
  also spends its 180 iterations on them. A cheaper converged step needs the contacts solved
  together with the tree, not another setting.
- Sleeping. Box2D lets bodies at rest sleep; its motors wake jointed bodies every frame, so only
  a lone module ever sleeps there. Here a creature without joints gets Chipmunk's sleeping with
  Box2D's thresholds (``lone_sleep_time`` 0.5 s below ``lone_sleep_speed`` 0.01 m/s): it rests
  at x = 5.0 as before (its x moves by less than 1e-10 m) and a frame costs about a quarter
  (0.5 us instead of 2).
- Not causes (measured): restitution (0 in both), friction (the
  Box2D mix 0.5: a box on a 30 deg slope slides as in Box2D, to 1%), joint error correction and
  contact bias (changing them moved nothing at the population level).

Hard landings still get ``impact_iterations`` (120) for that one step: Chipmunk has no two-point
block solver, and the extra sweeps keep a dropped box from sliding sideways.
"""

from __future__ import annotations

import logging
import math
from dataclasses import replace
from pathlib import Path
from typing import Any

import gymnasium as gym
import numpy as np
import pymunk
from gymnasium import spaces

from gesp_evo.environments.modular2d.body import (
    BodySpec,
    BodySpecError,
    ModuleParams,
    Node,
    Oscillator,
)
from gesp_evo.environments.modular2d.builder import (
    BuiltBody,
    PhysicsParams,
    StaticGround,
    add_ground,
    build_body,
    make_space,
)
from gesp_evo.environments.modular2d.landing import CIRCLE, RECT, Ground, land
from gesp_evo.environments.modular2d.oscillator import OscillatorBank
from gesp_evo.environments.modular2d.terrain import Terrain, load_terrain

try:  # Chipmunk's C accessors: ~4x cheaper per call than pymunk's Python properties.
    from pymunk._chipmunk_cffi import lib as _cp

    _GET_ANGLE = _cp.cpBodyGetAngle
    _GET_AVEL = _cp.cpBodyGetAngularVelocity
    _GET_POS = _cp.cpBodyGetPosition
    _GET_VEL = _cp.cpBodyGetVelocity
    _SET_RATE = _cp.cpSimpleMotorSetRate
    _SPACE_STEP = _cp.cpSpaceStep
    _RAW = True
except (ImportError, AttributeError):  # pragma: no cover - other pymunk builds
    _RAW = False
try:  # the compiled servo loop (built by setup.py when a C compiler is there; optional)
    from pymunk._chipmunk_cffi import ffi as _ffi

    from gesp_evo.environments.modular2d._servo import ServoLoop as _ServoLoop

    _COMPILED = _RAW
except ImportError:  # pragma: no cover - installs without a compiler
    _COMPILED = False
#: True when this install carries the compiled servo loop (``_servo.c``) and the world runs it;
#: False when every episode runs the Python fallback (same results, slower: docs/benchmarks.md).
COMPILED_LOOP: bool = _COMPILED
_FALLBACK_WARNED = False


def _warn_fallback_once() -> None:
    """Say once per process that the slow loop runs, and how to get the fast one."""
    global _FALLBACK_WARNED
    if not _FALLBACK_WARNED:
        _FALLBACK_WARNED = True
        logging.getLogger(__name__).warning(
            "the 2D world runs its Python servo loop (same results, several times slower): "
            "install a binary wheel of gesp-evo, or reinstall with a C compiler on PATH")

try:  # one C call that reads every body's angle and spin (pymunk >= 6.6)
    from pymunk import batch as _batch

    _SPIN_FIELDS = _batch.BodyFields.ANGLE | _batch.BodyFields.ANGULAR_VELOCITY
    _BATCH = _RAW
except (ImportError, AttributeError):  # pragma: no cover
    _BATCH = False

def _address(x: Any) -> int:
    """A cffi pointer as the integer the compiled loop takes."""
    return int(_ffi.cast("uintptr_t", x))


_SERVO_FUNCTIONS: list[int] = []


def _servo_functions() -> list[int]:
    """The Chipmunk entry points the compiled loop calls, looked up once per process."""
    if not _SERVO_FUNCTIONS:
        _SERVO_FUNCTIONS.extend(_address(_ffi.addressof(_cp, name)) for name in (
            "cpSpaceStep", "cpBodyGetAngle", "cpBodyGetAngularVelocity", "cpBodyGetPosition",
            "cpBodyGetVelocity", "cpSimpleMotorSetRate", "cpBodySetPosition", "cpBodySetAngle",
            "cpBodySetVelocity", "cpBodySetAngularVelocity", "cpSpaceSetIterations"))
    return _SERVO_FUNCTIONS


#: Look-ahead of one step (see the module docstring, "Step order").
_DT = 1.0 / 50.0


def _ahead(body, dt: float = _DT) -> float:
    """A body's angle as Box2D would report it at this point of the step (angle + w*dt)."""
    return body.angle + body.angular_velocity * dt


#: Observation bounds in closed loop: joint angles (rad, limits are +-pi/2) and joint speeds
#: (rad/s; the servo asks for at most ~9); values beyond are clipped.
OBS_MAX_ANGLE = math.pi
OBS_MAX_SPEED = 100.0
TRAIN_T_MAX = 4800
TEST_T_MAX = 10000
MODES = ("train", "test")
CONTROLS = ("open_loop", "closed_loop")


def default_body() -> BodySpec:
    """A small three-module creature (a torso with two legs in anti-phase), used when no body
    is given so that ``gym.make("gesp_evo/Modular2D-v0")`` works out of the box."""
    torso = ModuleParams("rect", width=0.5, height=0.5, angle=math.pi / 2)
    leg = ModuleParams("rect", width=0.2, height=0.8, angle=math.pi / 2)
    return BodySpec(
        (
            Node(torso),
            Node(leg, parent=0, site="left", oscillator=1),
            Node(leg, parent=0, site="right", oscillator=2),
        ),
        (
            Oscillator(),
            Oscillator(amplitude=0.8, phase=0.0, frequency=0.1, offset=0.0),
            Oscillator(amplitude=0.8, phase=math.pi, frequency=0.1, offset=0.0),
        ),
    )


def coerce_body(body: BodySpec | dict | str | Path | None) -> BodySpec:
    """A BodySpec from a spec, a mapping, a JSON string or a JSON file path (None: default)."""
    if body is None:
        return default_body()
    if isinstance(body, BodySpec):
        return body
    if isinstance(body, dict):
        return BodySpec.from_dict(body)
    if isinstance(body, str) and body.lstrip().startswith("{"):
        return BodySpec.from_json(body)
    if isinstance(body, str | Path):
        return BodySpec.load(body)
    raise BodySpecError(
        f"body must be a BodySpec, a mapping, JSON or a path, got {type(body).__name__}"
    )

#: what an open-loop step with the compiled loop passes as joint targets (it reads none)
_NO_TARGETS: list[float] = []


class Modular2DEnv(gym.Env):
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
        if _RAW:
            self._hbodies = [b._body for b in built.bodies]
            self._hroot = root._body
            self._hspace = space._space
            self._jtab = [
                (j.parent, j.child, j.ref, j.oscillator, j.motor) for j in built.joints
            ]
        else:  # pragma: no cover
            self._jtab = [(j.parent, j.child, j.ref, j.oscillator, j.motor) for j in built.joints]
        if self.control == "closed_loop":  # target k drives joint k
            self._jtab = [(p, c, ref, k, m) for k, (p, c, ref, _o, m) in enumerate(self._jtab)]
        self._gain = self.params.p_gain
        self._dt = self.params.dt / substeps  # one (sub-)step: the look-ahead and step length
        self._idt = 1.0 / self.params.dt  # the servo's rates act over the whole frame
        self._lim = self.params.joint_limit if self.params.speculative_limits else math.inf
        self._capw = (self._lim + self.params.limit_slop) * self._idt
        self._kill = self.mode == "train"
        self._land_events = 0
        self._land: tuple[Ground, float, float, float] | None = None
        if self.params.continuous_landing:
            p = self.params
            self._land = (self._ground(), p.landing_friction(self.terrain.friction),
                          p.collision_slop, self._dt)
            self._land_tab = []
            for body, k in zip(built.bodies, built.node_of_body, strict=True):
                m = self.body.nodes[k].module
                if m.kind == "rect":
                    row = (RECT, 0.5 * m.width, 0.5 * m.height, p.skin + p.ground_skin)
                else:
                    row = (CIRCLE, m.radius, m.radius, m.radius + p.ground_skin)
                self._land_tab.append((body, *row, body.mass, body.moment))
        self._servo = self._compiled_loop(oscillators) if self.use_compiled and _COMPILED else None
        if not _COMPILED:
            _warn_fallback_once()
        # the Python fallbacks: numpy on one batched read for big bodies, else per-body calls
        self._vec = (self._servo is None and _BATCH
                     and len(self._jtab) >= self.VECTOR_MIN_JOINTS)
        if self._vec:
            cols = list(zip(*self._jtab, strict=True))
            self._vp = np.array(cols[0], dtype=np.intp)
            self._vc = np.array(cols[1], dtype=np.intp)
            self._vref = np.array(cols[2], dtype=np.float64)
            self._vosc = np.array(cols[3], dtype=np.intp)
            self._vmotors = list(cols[4])
            self._vbuf = _batch.Buffer()
            ids = _batch.Buffer()
            _batch.get_space_bodies(space, _batch.BodyFields.BODY_ID, ids)
            order = list(memoryview(ids.int_buf()).cast("P"))  # the static body comes last
            if order[: len(built.bodies)] != [b.id for b in built.bodies]:  # pragma: no cover
                self._vec = False
        return self._observe(), {"objective": self._x}

    def _compiled_loop(self, oscillators: tuple[Oscillator, ...]) -> Any:
        """The C loop over this world's Chipmunk objects (it keeps the space and body alive)."""
        address = _address
        functions = _servo_functions()
        land: dict[str, Any] = {}
        if self._land is not None:
            g, mu, slop, _dt = self._land
            land = {"ground": (g.xs, g.ys, g.k, g.nx, g.ny), "mu": mu, "linear_slop": slop,
                    "shapes": [tuple(float(v) for v in row[1:]) for row in self._land_tab]}
        jtab = self._jtab
        assert self.built is not None  # reset() builds the world before the loop
        if self._open:
            params = [(o.amplitude, o.phase, o.frequency, o.offset) for o in oscillators]
            active = list(self._bank.active)
        else:  # closed loop: target k drives joint k, no oscillators run
            params = [(0.0, 0.0, 0.0, 0.0)] * len(jtab)
            active = []
        bodies = self.built.bodies
        return _ServoLoop(
            keepalive=(self.space, self.built),
            space=address(self._hspace),
            functions=functions,
            bodies=[address(h) for h in self._hbodies],
            parent=[row[0] for row in jtab],
            child=[row[1] for row in jtab],
            ref=[row[2] for row in jtab],
            osc=[row[3] for row in jtab],
            motors=[address(row[4]) for row in jtab],
            oscillators=params,
            active=active,
            gain=self.params.p_gain,
            dt=self.params.dt,
            limit=self._lim,
            slop=self.params.limit_slop,
            root=next(i for i, b in enumerate(bodies) if b is self.built.root),
            substeps=self._substeps,
            iterations=self._iterations,
            **land,
        )

    def _ground(self) -> Ground:
        """The terrain as the landing pass reads it (built once per terrain object)."""
        cached = getattr(self, "_ground_cache", None)
        if cached is None or cached[0] is not self.terrain:
            cached = self._ground_cache = (self.terrain, Ground(self.terrain.points))
        return cached[1]

    def _observe(self) -> Any:
        if self.control == "open_loop":
            return 0
        assert self.built is not None  # step() checked it
        bodies = self.built.bodies
        n = len(self.built.joints)
        obs = np.empty(2 * n, dtype=np.float32)
        for k, j in enumerate(self.built.joints):
            p, c = bodies[j.parent], bodies[j.child]
            obs[k] = _ahead(c, self._dt) - _ahead(p, self._dt) - j.ref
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
        elif _RAW and not self._first_step:
            if self._vec:
                self._drive_vectorised(targets, gain)
            elif jtab:
                ga = _GET_ANGLE
                gw = _GET_AVEL
                dt = self._dt
                ang = [ga(h) + gw(h) * dt for h in self._hbodies]
                sr = _SET_RATE
                lim = self._lim
                capw = self._capw
                idt = self._idt
                for pk, ck, ref, oi, m in jtab:
                    a = ang[ck] - ang[pk] - ref
                    r = gain * (a - targets[oi])
                    if a >= lim:  # at a limit: no further in, back to within the slop
                        f = a * idt - capw
                        if f < 0.0:
                            f = 0.0
                        if r < f:
                            r = f
                    elif a <= -lim:
                        c = a * idt + capw
                        if c > 0.0:
                            c = 0.0
                        if r > c:
                            r = c
                    sr(m, r)
            self._physics(boost, False)
            x = _GET_POS(self._hroot).x + _GET_VEL(self._hroot).x * self._dt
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

    def _physics(self, boost: Any, public: bool) -> None:
        """One frame of physics in Python, as the compiled loop's ``physics_step`` does it:
        ``substeps`` Chipmunk steps of ``dt / substeps`` with the motor rates held, each
        followed by the landing pass; an impact boost lasts the one sub-step it fired in.
        ``public``: the first step goes through pymunk's ``space.step``, which flushes its
        pending checks once per episode."""
        assert self.space is not None  # set with self.built by reset()
        h = self._dt
        many = self._substeps > 1
        for s in range(self._substeps):
            if public and s == 0 or not _RAW:
                self.space.step(h)
            else:
                _SPACE_STEP(self._hspace, h)
            if many and boost is not None and boost.boosted:
                self.space.iterations = boost.base  # (boosted stays set: one boost a frame)
            if self._land is not None:
                self._land_pass()
        if boost is not None and boost.boosted:
            boost.restore()

    def _land_pass(self) -> int:
        """The landing (TOI) pass of :mod:`landing` over every module, in Python (the compiled
        loop runs the same arithmetic in C after its own steps); how many modules landed."""
        assert self._land is not None  # callers check it
        g, mu, slop, dt = self._land
        before = self._land_events
        for body, kind, hx, hy, rad, mass, moment in self._land_tab:
            p = body.position
            v = body.velocity
            out = land(g, kind, hx, hy, rad, mass, moment, mu, slop, dt,
                       p.x, p.y, body.angle, v.x, v.y, body.angular_velocity)
            if out is not None:
                body.position = (out[0], out[1])
                body.angle = out[2]
                body.velocity = (out[3], out[4])
                body.angular_velocity = out[5]
                self._land_events += 1
        return self._land_events - before

    @property
    def runs_compiled(self) -> bool:
        """Whether this episode's frames run in the compiled servo loop (after ``reset``)."""
        return self._servo is not None

    @property
    def land_events(self) -> int:
        """Modules put back to their time of impact since the last reset (landing pass)."""
        if self._servo is not None:
            return self._land_events + self._servo.land_events
        return self._land_events

    def _drive_vectorised(self, targets: list[float], gain: float) -> None:
        assert self.space is not None  # set by reset()
        buf = self._vbuf
        buf.clear()
        _batch.get_space_bodies(self.space, _SPIN_FIELDS, buf)
        f = np.frombuffer(buf.float_buf(), dtype=np.float64)
        ang = f[0::2] + f[1::2] * self._dt
        a = ang[self._vc] - ang[self._vp] - self._vref
        r = gain * (a - np.array(targets)[self._vosc])
        s = a * self._idt
        f = s - self._capw
        f = np.where(f < 0.0, 0.0, f)
        c = s + self._capw
        c = np.where(c > 0.0, 0.0, c)
        r = np.where(a >= self._lim, np.where(r < f, f, r),
                     np.where(a <= -self._lim, np.where(r > c, c, r), r))
        sr = _SET_RATE
        for m, v in zip(self._vmotors, r.tolist(), strict=True):
            sr(m, v)

    def _slow_drive(self, jtab: list, targets: list[float], gain: float) -> None:
        assert self.built is not None  # set by reset()
        bodies = self.built.bodies
        idt, lim, capw = self._idt, self._lim, self._capw
        for pk, ck, ref, oi, m in jtab:
            a = _ahead(bodies[ck], self._dt) - _ahead(bodies[pk], self._dt) - ref
            r = gain * (a - targets[oi])
            if a >= lim:
                r = max(r, max(a * idt - capw, 0.0))
            elif a <= -lim:
                r = min(r, min(a * idt + capw, 0.0))
            if _RAW:
                _SET_RATE(m, r)
            else:  # pragma: no cover
                m.rate = r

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
            [_ahead(b[j.child], dt) - _ahead(b[j.parent], dt) - j.ref for j in self.built.joints]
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

