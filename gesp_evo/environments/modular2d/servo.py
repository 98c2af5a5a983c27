"""The 2D world's servo drivers: the compiled loop, the Python per-body and vectorised servos.

Per frame the oscillators advance, the servo reads every body's angle and sets every joint's
motor rate, Chipmunk steps and the landing pass runs. Done from Python that costs as much as
the physics step itself, so it runs in the compiled ``_servo.c`` when the install built it
(``Modular2DEnv.use_compiled``), leaving a few us of Python per frame (env.step, wrappers,
rollout). The Python drivers here remain as the fallback and as the reference the tests hold
the compiled loop to, bit for bit: per-body C accessor calls for small bodies, numpy on one
batched read of all bodies for big ones (``VECTOR_MIN_JOINTS``), and pymunk's properties when
neither accessor exists. All of them clamp a motor at a joint limit the way Box2D's limit acts.

:class:`ServoDrivers` is a part of ``Modular2DEnv`` (a mixin): it sets the drivers up over the
world ``reset`` built and drives it; the env owns the episode, the modes and the objective.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pymunk

from gesp_evo.environments.modular2d.body import BodySpec, Oscillator
from gesp_evo.environments.modular2d.builder import BuiltBody, PhysicsParams
from gesp_evo.environments.modular2d.chipmunk import (
    BATCH,
    COMPILED,
    GET_ANGLE,
    GET_AVEL,
    RAW,
    SET_RATE,
    SPACE_STEP,
    SPIN_FIELDS,
    ServoLoop,
    address,
    ahead,
    batch,
    servo_functions,
    warn_fallback_once,
)
from gesp_evo.environments.modular2d.landing import Ground, land_all, landing_table
from gesp_evo.environments.modular2d.oscillator import OscillatorBank
from gesp_evo.environments.modular2d.terrain import Terrain


class ServoDrivers:
    """The servo drivers of one episode of ``Modular2DEnv`` (see the module docstring)."""

    # set by Modular2DEnv (its knobs and the world reset() built)
    VECTOR_MIN_JOINTS: int
    use_compiled: bool
    params: PhysicsParams
    terrain: Terrain
    body: BodySpec
    space: pymunk.Space | None
    built: BuiltBody | None
    control: str
    _open: bool
    _bank: OscillatorBank
    _boost: Any
    _substeps: int
    _iterations: int
    _land_events: int

    def _setup_drivers(self, oscillators: tuple[Oscillator, ...]) -> None:
        """The drivers over the world ``reset`` just built: joint table, gains, the landing
        pass, the compiled loop when it runs, else the vectorised servo for big bodies."""
        built, space = self.built, self.space
        assert built is not None and space is not None  # reset() built them
        if RAW:
            self._hbodies = [b._body for b in built.bodies]
            self._hroot = built.root._body
            self._hspace = space._space
            self._jtab = [
                (j.parent, j.child, j.ref, j.oscillator, j.motor) for j in built.joints
            ]
        else:  # pragma: no cover
            self._jtab = [(j.parent, j.child, j.ref, j.oscillator, j.motor) for j in built.joints]
        if self.control == "closed_loop":  # target k drives joint k
            self._jtab = [(p, c, ref, k, m) for k, (p, c, ref, _o, m) in enumerate(self._jtab)]
        self._gain = self.params.p_gain
        self._dt = self.params.dt / self._substeps  # one (sub-)step: the look-ahead and step length
        self._idt = 1.0 / self.params.dt  # the servo's rates act over the whole frame
        self._lim = self.params.joint_limit if self.params.speculative_limits else math.inf
        self._capw = (self._lim + self.params.limit_slop) * self._idt
        self._land_events = 0
        self._setup_landing()
        self._servo = self._compiled_loop(oscillators) if self.use_compiled and COMPILED else None
        if not COMPILED:
            warn_fallback_once()
        # the Python fallbacks: numpy on one batched read for big bodies, else per-body calls
        self._vec = (self._servo is None and BATCH
                     and len(self._jtab) >= self.VECTOR_MIN_JOINTS)
        if self._vec:
            self._setup_vectorised()

    def _setup_landing(self) -> None:
        """The landing pass's ground, constants and per-module table (None: it is off)."""
        self._land: tuple[Ground, float, float, float] | None = None
        if self.params.continuous_landing:
            assert self.built is not None  # reset() built it
            p = self.params
            self._land = (self._ground(), p.landing_friction(self.terrain.friction),
                          p.collision_slop, self._dt)
            self._land_tab = landing_table(self.built, self.body, p)

    def _setup_vectorised(self) -> None:
        """The vectorised servo's index arrays and read buffer (off when pymunk's body order
        is not the built one)."""
        built, space = self.built, self.space
        assert built is not None and space is not None  # reset() built them
        cols = list(zip(*self._jtab, strict=True))
        self._vp = np.array(cols[0], dtype=np.intp)
        self._vc = np.array(cols[1], dtype=np.intp)
        self._vref = np.array(cols[2], dtype=np.float64)
        self._vosc = np.array(cols[3], dtype=np.intp)
        self._vmotors = list(cols[4])
        self._vbuf = batch.Buffer()
        ids = batch.Buffer()
        batch.get_space_bodies(space, batch.BodyFields.BODY_ID, ids)
        order = list(memoryview(ids.int_buf()).cast("P"))  # the static body comes last
        if order[: len(built.bodies)] != [b.id for b in built.bodies]:  # pragma: no cover
            self._vec = False

    def _compiled_loop(self, oscillators: tuple[Oscillator, ...]) -> Any:
        """The C loop over this world's Chipmunk objects (it keeps the space and body alive)."""
        functions = servo_functions()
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
        return ServoLoop(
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

    def _drive_per_body(self, jtab: list, targets: list[float], gain: float) -> None:
        """The servo over per-body C accessor calls (the Python loop for small bodies)."""
        ga = GET_ANGLE
        gw = GET_AVEL
        dt = self._dt
        ang = [ga(h) + gw(h) * dt for h in self._hbodies]
        sr = SET_RATE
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

    def _drive_vectorised(self, targets: list[float], gain: float) -> None:
        """The servo in numpy over one batched read of every body (big bodies)."""
        assert self.space is not None  # set by reset()
        buf = self._vbuf
        buf.clear()
        batch.get_space_bodies(self.space, SPIN_FIELDS, buf)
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
        sr = SET_RATE
        for m, v in zip(self._vmotors, r.tolist(), strict=True):
            sr(m, v)

    def _slow_drive(self, jtab: list, targets: list[float], gain: float) -> None:
        """The servo through pymunk's properties (the first frame, and builds without the C
        accessors)."""
        assert self.built is not None  # set by reset()
        bodies = self.built.bodies
        idt, lim, capw = self._idt, self._lim, self._capw
        for pk, ck, ref, oi, m in jtab:
            a = ahead(bodies[ck], self._dt) - ahead(bodies[pk], self._dt) - ref
            r = gain * (a - targets[oi])
            if a >= lim:
                r = max(r, max(a * idt - capw, 0.0))
            elif a <= -lim:
                r = min(r, min(a * idt + capw, 0.0))
            if RAW:
                SET_RATE(m, r)
            else:  # pragma: no cover
                m.rate = r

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
            if public and s == 0 or not RAW:
                self.space.step(h)
            else:
                SPACE_STEP(self._hspace, h)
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
        landed = land_all(self._land_tab, *self._land)
        self._land_events += landed
        return landed
