"""Build a pymunk world (ground + creature) from a :class:`Terrain` and a :class:`BodySpec`.

Everything that makes the rebuild faithful to the Box2D original lives here as named constants
in :class:`PhysicsParams` (docs/modular2d.md): module masses and skins, friction mixing,
collision filtering, joint limits around the attach pose, motors with a torque cap, and the
build-time pruning rule. The environment only steps what this module builds.

A fresh :class:`pymunk.Space` is built for every episode: Chipmunk's broad phase orders contact
pairs by shape ids that keep counting up in a reused space, so reusing one would make the same
body give slightly different curves on its first and second evaluation.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import pymunk

from gesp_evo.environments.modular2d.body import BodySpec, ModuleParams
from gesp_evo.environments.modular2d.geometry import PRUNE_HEIGHT, Pose, attach, is_pruned

try:  # Chipmunk's C setters: building ~100 shapes per reset through pymunk's properties is slow
    from pymunk._chipmunk_cffi import ffi as _ffi
    from pymunk._chipmunk_cffi import lib as _cp
except ImportError:  # pragma: no cover
    _cp = None


def shape_props(shape: Any, friction: float, filt: pymunk.ShapeFilter, ctype: int):
    """Set friction, filter and collision type (elasticity stays at its default, 0) on a
    pymunk shape or a raw Chipmunk shape handle."""
    if _cp is not None:
        h = getattr(shape, "_shape", shape)
        _cp.cpShapeSetFriction(h, friction)
        _cp.cpShapeSetFilter(h, filt)
        _cp.cpShapeSetCollisionType(h, ctype)
    else:  # pragma: no cover
        shape.friction, shape.filter, shape.collision_type = friction, filt, ctype


#: Collision categories of the original: modules touch only the ground.
GROUND_CATEGORY = 0x0001
MODULE_CATEGORY = 0x0020
GROUND_FILTER = pymunk.ShapeFilter(categories=GROUND_CATEGORY)
#: Collision types used to hook the module-ground "begin" event (impact boost, see make_space).
MODULE_TYPE = 1
GROUND_TYPE = 2
MODULE_FILTER = pymunk.ShapeFilter(categories=MODULE_CATEGORY, mask=GROUND_CATEGORY)


def _bias_per_step(fraction: float, dt: float) -> float:
    """Chipmunk's bias is the error left after one second; this gives the value that removes
    ``fraction`` of the error every step of length ``dt`` (Box2D's Baumgarte factor style)."""
    return (1.0 - fraction) ** (1.0 / dt)


@dataclass(frozen=True)
class PhysicsParams:
    """Simulation constants (defaults: the paper's world, docs/modular2d.md).

    Attributes:
        dt: step length; one physics step per control frame (50 Hz).
        gravity: world gravity in m/s^2.
        iterations: fewest Chipmunk solver iterations per step (contacts and joints share
            them). The original ran 180 velocity + 60 position iterations in Box2D, a converged
            solve; Chipmunk's Gauss-Seidel needs more sweeps the more joints a creature has.
        iterations_per_joint: iterations per joint of the creature (docs/modular2d.md,
            "Solver convergence": the lowest rate measured to keep the fidelity checks); 0
            makes ``iterations`` a fixed count.
        large_joints: from this many joints on (16+ modules) a creature gets
            ``large_iterations_per_joint`` instead: a 14-joint creature 56 iterations, a
            15-joint one 45.
        large_iterations_per_joint: iterations per joint of the large creatures; on 1,348
            random bodies of 16+ modules they end early (x < 0) as often at 3 per joint as at
            180 iterations (docs/modular2d.md, "Solver iterations"). Only used when
            ``iterations_per_joint`` is not 0.
        max_iterations: the most iterations any creature gets (Box2D's 180).
        impact_iterations: iterations used instead on a step where a module starts touching
            the ground (0: never). Chipmunk has no block solver for two-point contacts, so a
            hard landing solved with few iterations leaves an asymmetric impulse that slides a
            dropped box by ~5e-4 m; solving only those steps with many iterations removes it
            at a small average cost (landings are rare frames).
        impact_speed: the boost applies only when the touching module moves at least this fast
            (m/s): gentle touch-downs of walking feet converge without it.
        collision_slop: allowed overlap before contacts push apart (Box2D's linear slop).
        contact_correction: share of contact overlap removed per step (Box2D's Baumgarte 0.2).
        joint_correction: share of joint error (pivot drift, limit overshoot) removed per step.
        module_friction: the modules' Box2D friction; mixed Box2D-style with the ground's as
            sqrt(f_module * f_ground) = 0.5 on the paper's ground (pymunk multiplies instead,
            so the pymunk friction of a module is set to sqrt(f_m * f_g) / f_g).
        density: module density (mass = area, the skin adds no mass as in Box2D).
        skin: rounding radius of boxes (Box2D's polygon radius of 0.01 m).
        ground_skin: rounding radius of the ground polygons (Box2D edges carry the same skin).
        motor_max_torque: torque cap of every joint motor (N m).
        p_gain: servo gain: motor speed = p_gain * (target - joint angle) in rad/s.
        joint_limit: joints move within +-joint_limit of their attach pose.
        speculative_limits: make the servo act as Box2D's revolute limit does: a joint at or
            past a limit cannot be driven further in, and one more than ``limit_slop`` past it
            is driven back; inside the limits the motor is free, so a joint arriving at speed
            overshoots for a step, as in Box2D. Chipmunk's own limit joint then sits at
            ``joint_limit + limit_slop`` and only catches loads beyond the motor's torque.
            False: Chipmunk's limits at ``joint_limit`` alone (they push back with velocity).
        limit_slop: how far past a limit a joint may rest (Box2D's angular slop, 2 deg).
        continuous_landing: run the landing (time-of-impact) pass of :mod:`landing` after each
            step, as Box2D's continuous collision does (``collision_slop`` is its linear slop).
        lone_sleep_time: a creature without joints sleeps after resting this long (s), as
            Box2D's bodies do (0: never); Chipmunk's idle rule with ``lone_sleep_speed``
            (m/s, Box2D's linear sleep tolerance). Jointed creatures never sleep (Box2D's
            motors wake them every frame).
        substeps: Chipmunk steps per frame (of ``dt / substeps``, the servo's rates held) for
            creatures of ``substep_min_joints`` joints or more, each with
            ``substep_iterations`` iterations; 1: one step per frame (the default: sub-steps
            cost more at equal fidelity here, see docs/modular2d.md, "Sub-stepping").
        substep_iterations: iterations per sub-step when sub-stepping.
        substep_min_joints: the fewest joints a sub-stepped creature has.
        spawn: centre of the root module at reset (angle 0).
        prune_height: children whose centre sits too low are not built.
    """

    dt: float = 1.0 / 50.0
    gravity: tuple[float, float] = (0.0, -10.0)
    iterations: int = 30
    iterations_per_joint: float = 4.0
    large_joints: int = 15
    large_iterations_per_joint: float = 3.0
    max_iterations: int = 180
    impact_iterations: int = 120
    impact_speed: float = 1.0
    collision_slop: float = 0.005
    contact_correction: float = 0.2
    joint_correction: float = 0.2
    module_friction: float = 0.1
    density: float = 1.0
    skin: float = 0.01
    ground_skin: float = 0.01
    motor_max_torque: float = 50.0
    p_gain: float = 1.9
    joint_limit: float = math.pi / 2
    speculative_limits: bool = True
    limit_slop: float = math.radians(2.0)
    continuous_landing: bool = True
    lone_sleep_time: float = 0.5
    lone_sleep_speed: float = 0.01
    substeps: int = 1
    substep_iterations: int = 10
    substep_min_joints: int = 1
    spawn: tuple[float, float] = (5.0, 7.0)
    prune_height: float = PRUNE_HEIGHT

    def solver_schedule(self, n_joints: int) -> tuple[int, int]:
        """(sub-steps per frame, iterations per sub-step) for a creature with ``n_joints``."""
        if self.substeps > 1 and n_joints >= self.substep_min_joints:
            return self.substeps, self.substep_iterations
        return 1, self.solver_iterations(n_joints)

    def solver_iterations(self, n_joints: int) -> int:
        """Iterations for a creature with ``n_joints`` joints: ``iterations_per_joint`` each
        (``large_iterations_per_joint`` from ``large_joints`` joints on), at least
        ``iterations`` and at most ``max_iterations`` (docs/modular2d.md, "Solver
        iterations")."""
        rate = self.iterations_per_joint
        if rate > 0 and n_joints >= self.large_joints:
            rate = self.large_iterations_per_joint
        scaled = min(self.max_iterations, math.ceil(rate * n_joints))
        return max(self.iterations, scaled)

    def landing_friction(self, ground_friction: float) -> float:
        """Module-ground friction as Box2D mixes it: sqrt(f_module * f_ground)."""
        return math.sqrt(self.module_friction * max(ground_friction, 0.0))

    def module_shape_friction(self, ground_friction: float) -> float:
        """pymunk friction of a module so that module-ground friction is Box2D's mix."""
        if ground_friction <= 0:
            return 0.0
        return math.sqrt(self.module_friction * ground_friction) / ground_friction


@dataclass
class Joint:
    """One built joint: which bodies it links, its reference angle, where its pivot sits on
    the parent, and its three Chipmunk constraints (raw handles, see :func:`raw_constraint`;
    pymunk objects on a pymunk without cffi access)."""

    parent: int  # index into BuiltBody.bodies
    child: int
    ref: float
    oscillator: int
    motor: Any
    limit: Any
    pivot: Any
    anchor: tuple[float, float] = (0.0, 0.0)  # the pivot in the parent's frame


def _releaser(get_space: Any, remove: Any, free: Any, null: Any) -> Any:
    """What pymunk does when it frees a shape or a constraint: take it out of its space, then
    free it. The Chipmunk functions are bound here, once, not looked up in this module when a
    handle is freed: a handle still alive when the interpreter exits is freed after the module's
    globals are gone (seen with a daemon thread alive at exit), and a lookup there fails."""

    def release(handle: Any) -> None:
        space = get_space(handle)
        if space != null:
            remove(space, handle)
        free(handle)

    return release


if _cp is not None:
    _free_constraint = _releaser(_cp.cpConstraintGetSpace, _cp.cpSpaceRemoveConstraint,
                                 _cp.cpConstraintFree, _ffi.NULL)
    _free_shape = _releaser(_cp.cpShapeGetSpace, _cp.cpSpaceRemoveShape, _cp.cpShapeFree,
                            _ffi.NULL)


def raw_shape(handle: Any) -> Any:
    """A new Chipmunk shape owned by Python, freed as pymunk frees its own (see
    :func:`raw_constraint` for why). Nothing reads it through pymunk: the impact boost reads
    the arbiter's bodies from Chipmunk, and drawing reads the module sizes from the spec."""
    return _ffi.gc(handle, _free_shape)


def raw_constraint(handle: Any) -> Any:
    """A new Chipmunk constraint owned by Python: freed (and taken out of its space first) when
    the last reference goes, as pymunk's own constraints are.

    Why not pymunk's classes: their Python construction (user-data handles, weak references
    from both bodies, typed attribute hooks) cost more than everything else in a reset, three
    constraints per joint. The Chipmunk calls are the ones pymunk makes, so the simulation is
    bit-identical.
    """
    return _ffi.gc(handle, _free_constraint)


@dataclass
class BuiltBody:
    """The creature as built: bodies in build order (root first) and joints in build order.

    ``node_of_body[k]`` is the spec node index of body ``k``; joint ``k`` hangs body ``k + 1``
    from its parent and is driven by the oscillator of that node.
    """

    spec: BodySpec
    bodies: list[pymunk.Body] = field(default_factory=list)
    #: Chipmunk shape handles (:func:`raw_shape`), one per body (pymunk shapes without cffi)
    shapes: list[Any] = field(default_factory=list)
    node_of_body: list[int] = field(default_factory=list)
    joints: list[Joint] = field(default_factory=list)

    @property
    def root(self) -> pymunk.Body:
        return self.bodies[0]

    def counts(self) -> dict[str, int]:
        """Tree nodes in the spec, bodies actually built, joints built (cf. the reference CSV's
        ``n_tree_nodes, n_bodies, n_joints``)."""
        return {
            "n_tree_nodes": len(self.spec.nodes),
            "n_bodies": len(self.bodies),
            "n_joints": len(self.joints),
        }

    def take_out_of(self, space: pymunk.Space) -> None:
        """Remove the creature from ``space`` (which :func:`build_body` filled), before the
        space is dropped.

        Why: the objects are added past pymunk's registry (:func:`add_raw`), so the space does
        not keep them alive, and a dropped space is freed whenever the garbage collector gets
        to it (its impact boost makes a reference cycle), in whichever thread runs the
        collection, while this creature's objects are freed by reference count in the thread
        that dropped them. Both take the objects out of the same Chipmunk space, and cffi
        releases the GIL around each call, so with worlds in two threads the two collided
        (Chipmunk aborted the process: a constraint "removed twice"). Taken out here, in the
        owner's thread, the freed space is empty and no finaliser touches it.
        """
        if _cp is None:  # pragma: no cover
            space.remove(*self.shapes, *(c for j in self.joints
                                         for c in (j.motor, j.limit, j.pivot)), *self.bodies)
            return
        h = space._space
        for shape in self.shapes:
            _cp.cpSpaceRemoveShape(h, shape)
        for j in self.joints:
            for constraint in (j.motor, j.limit, j.pivot):
                _cp.cpSpaceRemoveConstraint(h, constraint)
        for body in self.bodies:
            _cp.cpSpaceRemoveBody(h, body._body)


class ImpactBoost:
    """Raises ``space.iterations`` for the current step when a module first touches the ground.

    The ``begin`` callback runs inside ``cpSpaceStep`` after collision detection and before
    the solver loop reads the iteration count, so the boost applies to the landing step itself.
    Whoever steps the space calls :meth:`restore` afterwards when :attr:`boosted` is set.
    """

    __slots__ = ("space", "base", "high", "min_speed_sq", "boosted", "count", "_a", "_b")

    def __init__(self, space: pymunk.Space, base: int, high: int, min_speed: float = 0.0) -> None:
        self.space = space
        self.min_speed_sq = min_speed * min_speed
        self.base = base
        self.high = high
        self.boosted = False
        self.count = 0  # boosted steps so far (for benchmarks)
        if _cp is not None:  # the arbiter's bodies, read straight from Chipmunk
            self._a, self._b = _ffi.new("cpBody *[1]"), _ffi.new("cpBody *[1]")

    def begin(self, arbiter: pymunk.Arbiter, space: pymunk.Space, data: object) -> None:
        if self.boosted:
            return
        # only hard landings need it: a walking foot touching down gently converges anyway
        if _cp is not None:  # (the module's shape is a raw handle: pymunk cannot map it back)
            _cp.cpArbiterGetBodies(arbiter._arbiter, self._a, self._b)
            v = _cp.cpBodyGetVelocity(self._a[0])
        else:  # pragma: no cover
            v = arbiter.bodies[0].velocity
        if v.x * v.x + v.y * v.y >= self.min_speed_sq:
            self.boosted = True
            self.count += 1
            space.iterations = self.high

    def restore(self) -> None:
        self.boosted = False
        self.space.iterations = self.base


def make_space(params: PhysicsParams) -> tuple[pymunk.Space, ImpactBoost | None]:
    """An empty space with the world's gravity, solver settings and no sleeping or damping,
    plus its impact boost (None when ``impact_iterations`` does not exceed ``iterations``)."""
    space = pymunk.Space()
    space.gravity = params.gravity
    space.iterations = params.iterations
    space.damping = 1.0
    space.collision_slop = params.collision_slop
    space.collision_bias = _bias_per_step(params.contact_correction, params.dt)
    boost = None
    if params.impact_iterations > params.iterations:
        boost = ImpactBoost(
            space, params.iterations, params.impact_iterations, params.impact_speed
        )
        space.on_collision(MODULE_TYPE, GROUND_TYPE, begin=boost.begin)
    return space, boost


def add_raw(
    space: pymunk.Space,
    bodies: list[pymunk.Body],
    shapes: list[Any],
    constraints: list[Any],
) -> None:
    """Add objects to the Chipmunk space directly, in the order ``space.add`` would (bodies,
    then shapes, then constraints), skipping pymunk's Python registry of them.

    Why: pymunk's ``add`` costs ~5 us per object in Python bookkeeping, more than a short
    evaluation's physics per module. The Chipmunk state is the same as after ``space.add``, so
    trajectories are bit-identical. The caller keeps the Python objects alive (pymunk's space no
    longer does) and must not use ``space.remove`` on them; pymunk's space finaliser still
    takes every object out of the Chipmunk space before freeing it, so dropping the space is
    safe.
    """
    if _cp is None:  # pragma: no cover
        space.add(*bodies, *shapes, *constraints)
        return
    h = space._space
    for body in bodies:
        _cp.cpSpaceAddBody(h, body._body)
    for shape in shapes:  # raw handles (raw_shape, or a pymunk shape's ``_shape``)
        _cp.cpSpaceAddShape(h, shape)
    for constraint in constraints:  # raw handles (raw_constraint)
        _cp.cpSpaceAddConstraint(h, constraint)


def _module_body(m: ModuleParams, pose: Pose, params: PhysicsParams, friction: float):
    if m.kind == "rect":
        mass = params.density * m.width * m.height
        body = pymunk.Body(mass, pymunk.moment_for_box(mass, (m.width, m.height)))
    else:
        mass = params.density * math.pi * m.radius**2
        body = pymunk.Body(mass, pymunk.moment_for_circle(mass, 0.0, m.radius))
    body.position = (pose.x, pose.y)
    body.angle = pose.theta
    shape: Any
    if _cp is None:  # pragma: no cover
        if m.kind == "rect":
            shape = pymunk.Poly.create_box(body, (m.width, m.height), radius=params.skin)
        else:
            shape = pymunk.Circle(body, m.radius)
    elif m.kind == "rect":  # the calls pymunk's Poly.create_box and Circle make
        shape = raw_shape(_cp.cpBoxShapeNew(body._body, m.width, m.height, params.skin))
    else:
        shape = raw_shape(_cp.cpCircleShapeNew(body._body, m.radius, (0.0, 0.0)))
    shape_props(shape, friction, MODULE_FILTER, MODULE_TYPE)
    return body, shape


def build_body(
    space: pymunk.Space,
    spec: BodySpec,
    params: PhysicsParams,
    ground_friction: float,
) -> BuiltBody:
    """Add the creature to ``space`` in depth-first order, pruning as the original did.

    A node is built when its parent was built and its own centre passes the pruning rule; a
    pruned node drops its whole subtree. Each joint is a pivot at the attachment site, a rotary
    limit of +-``joint_limit`` around the attach pose and a torque-capped motor.
    """
    built = BuiltBody(spec)
    friction = params.module_shape_friction(ground_friction)
    bias = _bias_per_step(params.joint_correction, params.dt)
    outer = params.joint_limit + (params.limit_slop if params.speculative_limits else 0.0)
    poses: dict[int, Pose] = {}
    body_of_node: dict[int, int] = {}
    motors: list[object] = []
    limits: list[object] = []
    pivots: list[object] = []
    for i, node in enumerate(spec.nodes):
        if i == 0:
            pose = Pose(params.spawn[0], params.spawn[1], 0.0)
        else:
            if node.parent not in body_of_node:
                continue  # parent pruned: the subtree goes with it
            parent_mod = spec.nodes[node.parent].module
            att = attach(poses[node.parent], parent_mod, node.site or "top", node.module)
            pose = att.child
            if is_pruned(node.module, pose, params.prune_height):
                continue
        body, shape = _module_body(node.module, pose, params, friction)
        k = len(built.bodies)
        built.bodies.append(body)
        built.shapes.append(shape)
        built.node_of_body.append(i)
        poses[i] = pose
        body_of_node[i] = k
        if i == 0:
            continue
        pk = body_of_node[node.parent]
        parent = built.bodies[pk]
        anchor = (float(att.parent_anchor[0]), float(att.parent_anchor[1]))
        # (collide_bodies is moot: the collision filter already keeps modules apart)
        if _cp is not None:
            a, b = parent._body, body._body
            motor = raw_constraint(_cp.cpSimpleMotorNew(a, b, 0.0))
            limit = raw_constraint(
                _cp.cpRotaryLimitJointNew(a, b, att.ref - outer, att.ref + outer))
            pivot = raw_constraint(_cp.cpPivotJointNew2(
                a, b, anchor, (float(att.child_anchor[0]), float(att.child_anchor[1]))))
            _cp.cpConstraintSetMaxForce(motor, params.motor_max_torque)
            _cp.cpConstraintSetErrorBias(limit, bias)
            _cp.cpConstraintSetErrorBias(pivot, bias)
        else:  # pragma: no cover
            motor = pymunk.SimpleMotor(parent, body, 0.0)
            limit = pymunk.RotaryLimitJoint(parent, body, att.ref - outer, att.ref + outer)
            pivot = pymunk.PivotJoint(parent, body, att.parent_anchor, att.child_anchor)
            motor.max_force = params.motor_max_torque
            limit.error_bias = pivot.error_bias = bias
        built.joints.append(Joint(pk, k, att.ref, node.oscillator, motor, limit, pivot, anchor))
        motors.append(motor)
        limits.append(limit)
        pivots.append(pivot)
    # Chipmunk solves constraints in the order they were added, once per iteration: all motors
    # first, then all limits, then all pivots, so the hard constraints have the last word in
    # every iteration (this halved pivot drift at 30 iterations in a probe against per-joint
    # motor/limit/pivot order, at equal cost).
    add_raw(space, built.bodies, built.shapes, [*motors, *limits, *pivots])
    return built
