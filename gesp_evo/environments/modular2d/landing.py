"""Box2D's continuous collision for landings, rebuilt as a pass after each Chipmunk step.

Why: Box2D (the original's engine) runs a time-of-impact (TOI) pass after every step for each
dynamic body against the static ground. A module that would move more than three linear slops
(0.015 m) into the ground during the step is put back to the pose where it first reaches that
depth, pushed out to within 1.5 slops, its contacts with the ground are solved for that body
alone (joints are not part of a TOI sub-step), and it moves on with the solved velocity for the
rest of the step. Chipmunk has no such pass: a module falling at 5 m/s sinks ~0.04 m before its
contact pushes back over the next frames, and the contact is solved at that deep pose, so a box
landing on a corner spins differently. Measured against Box2D 2.3.10
(``tests/test_modular2d_fidelity.py``): a dropped 0.2 x 0.8 box is 0.0152 m above its resting
height in Box2D in its landing frame, while plain Chipmunk sinks to 0.024 m below it for two
frames. On the 2-5 body reference robots the median frame at which the two worlds first part by
more than 0.1 m went from 128 (right after landing) to about 1900.

How (Chipmunk moves bodies at the *start* of a step with the velocities solved in the previous
one, so the sweep Box2D tests in step ``t`` is the one Chipmunk will move through at the start
of step ``t + 1``): after ``cpSpaceStep``, for every module, sweep its pose linearly from ``p``
to ``p + v dt`` (angle likewise). If the end pose overlaps the ground by more than three slops
and the start pose does not, bisect for the fraction ``alpha`` where the overlap reaches three
slops, push the module out along the ground normal as Box2D's TOI position pass does, solve its
ground contacts there (friction, then the normal impulses, two points with Box2D's block
solver; Coulomb friction ``mu``, no restitution), and set its state so that Chipmunk's next
position update lands it where Box2D's TOI sub-step would: the TOI pose plus ``(1 - alpha) dt``
times the new velocity. The overlap of a box is taken at its four core corners, of a circle at
its centre, perpendicular to the ground piece under each point (exact on straight ground).

This module is the reference the compiled loop (``_servo.c``, ``land_body``) is held to bit for
bit: the same float operations in the same order, so keep the two in step.
"""

from __future__ import annotations

import math
from bisect import bisect_left
from collections.abc import Sequence
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    import numpy as np

#: Bisection steps for the TOI fraction (2^-24 of a step: far below Box2D's TOI tolerance).
BISECT_STEPS = 24
#: Sequential-impulse iterations of the single-body contact sub-step (1-2 contact points).
SOLVE_STEPS = 30
#: Push-out passes of the TOI position solve (Box2D: 20 TOI position iterations).
PUSH_STEPS = 20
#: kind codes shared with the C loop
RECT, CIRCLE = 0, 1


class Ground:
    """The terrain polyline with each piece's slope and upward unit normal, precomputed once so
    the Python and C passes use identical doubles."""

    __slots__ = ("xs", "ys", "k", "nx", "ny", "n")

    def __init__(self, points: Sequence[Sequence[float]] | np.ndarray) -> None:
        self.xs = [float(p[0]) for p in points]
        self.ys = [float(p[1]) for p in points]
        self.n = len(self.xs)
        self.k, self.nx, self.ny = [], [], []
        for i in range(self.n - 1):
            dx = self.xs[i + 1] - self.xs[i]
            if dx <= 0.0:  # a riser: treated as level (its side belongs to the next piece)
                k, nx, ny = 0.0, 0.0, 1.0
            else:
                k = (self.ys[i + 1] - self.ys[i]) / dx
                inv = 1.0 / math.sqrt(1.0 + k * k)
                nx, ny = -k * inv, inv
            self.k.append(k)
            self.nx.append(nx)
            self.ny.append(ny)

    def piece(self, x: float) -> int:
        """Index of the piece under ``x`` (which must lie within the terrain)."""
        i = bisect_left(self.xs, x) - 1
        if i < 0:
            i = 0
        if i > self.n - 2:
            i = self.n - 2
        return i


def _vertex_overlap(g: Ground, px: float, py: float, rad: float) -> tuple[float, int]:
    """How far a point carrying ``rad`` of skin reaches into the ground, and the piece; -1.0
    (and -1) off the terrain."""
    if px < g.xs[0] or px > g.xs[-1]:
        return -1.0, -1
    i = g.piece(px)
    yg = g.ys[i] + g.k[i] * (px - g.xs[i])
    return (yg - py) * g.ny[i] + rad, i


def deepest(g: Ground, kind: int, hx: float, hy: float, rad: float,
            x: float, y: float, a: float) -> tuple[float, int]:
    """Deepest overlap of a module at pose (x, y, a) with the ground (negative: clear) and the
    ground piece under that point (-1 off the terrain)."""
    if kind == CIRCLE:
        return _vertex_overlap(g, x, y, rad)
    c = math.cos(a)
    s = math.sin(a)
    best = -1.0
    piece = -1
    for lx, ly in ((-hx, -hy), (hx, -hy), (hx, hy), (-hx, hy)):
        d, i = _vertex_overlap(g, x + c * lx - s * ly, y + s * lx + c * ly, rad)
        if d > best:
            best = d
            piece = i
    return best, piece


def land(g: Ground, kind: int, hx: float, hy: float, rad: float, mass: float, moment: float,
         mu: float, slop: float, dt: float,
         x: float, y: float, a: float, vx: float, vy: float, w: float
         ) -> tuple[float, float, float, float, float, float] | None:
    """The TOI pass for one module (state as Chipmunk holds it after a step). Returns the new
    (x, y, angle, vx, vy, w), or None when the module does not land in this step.

    A box is ``kind=RECT`` with half extents ``hx, hy`` and ``rad`` its skin plus the ground's;
    a circle is ``kind=CIRCLE`` with ``hx`` its radius and ``rad`` radius plus ground skin.
    ``slop`` is Box2D's linear slop; ``mu`` the module-ground friction."""
    target = 3.0 * slop
    dx = vx * dt
    dy = vy * dt
    da = w * dt
    if deepest(g, kind, hx, hy, rad, x + dx, y + dy, a + da)[0] <= target:
        return None
    if deepest(g, kind, hx, hy, rad, x, y, a)[0] >= target:
        return None  # already in contact at the start: Box2D's TOI leaves it to the solver
    lo, hi = 0.0, 1.0
    for _ in range(BISECT_STEPS):
        mid = 0.5 * (lo + hi)
        if deepest(g, kind, hx, hy, rad, x + mid * dx, y + mid * dy, a + mid * da)[0] > target:
            hi = mid
        else:
            lo = mid
    xa, ya = _push_out(g, kind, hx, hy, rad, x + lo * dx, y + lo * dy, a + lo * da, slop)
    aa = a + lo * da
    contacts = _contacts(g, kind, hx, hy, rad, xa, ya, aa)
    vx, vy, w = _solve_contacts(contacts, 1.0 / mass, 1.0 / moment, mu, vx, vy, w)
    rest = (1.0 - lo) * dt
    # Chipmunk's next position update adds v*dt: start from where that lands at pose + rest*v
    return (xa + rest * vx - dt * vx, ya + rest * vy - dt * vy, aa + rest * w - dt * w,
            vx, vy, w)


def _push_out(g: Ground, kind: int, hx: float, hy: float, rad: float,
              xa: float, ya: float, aa: float, slop: float) -> tuple[float, float]:
    """Box2D's TOI position pass: push out (75 % of the overlap past one slop per pass, along
    the deepest point's normal) until the overlap is within 1.5 slops; the new (x, y)."""
    for _ in range(PUSH_STEPS):
        d, i = deepest(g, kind, hx, hy, rad, xa, ya, aa)
        if d <= 1.5 * slop or i < 0:
            break
        push = 0.75 * (d - slop)
        xa += push * g.nx[i]
        ya += push * g.ny[i]
    return xa, ya


def _contacts(g: Ground, kind: int, hx: float, hy: float, rad: float,
              xa: float, ya: float, aa: float) -> list[tuple[float, float, float, float]]:
    """The contacts at the TOI pose: lever arm (rx, ry) and ground normal (nx, ny) of each."""
    contacts: list[tuple[float, float, float, float]] = []
    if kind == CIRCLE:
        d, i = _vertex_overlap(g, xa, ya, rad)
        if d > 0.0:
            contacts.append((-g.nx[i] * hx, -g.ny[i] * hx, g.nx[i], g.ny[i]))  # hx: radius
    else:
        c = math.cos(aa)
        s = math.sin(aa)
        for lx, ly in ((-hx, -hy), (hx, -hy), (hx, hy), (-hx, hy)):
            px = xa + c * lx - s * ly
            py = ya + s * lx + c * ly
            d, i = _vertex_overlap(g, px, py, rad)
            if d > 0.0:
                contacts.append((px - xa, py - ya, g.nx[i], g.ny[i]))
    return contacts


def _solve_contacts(contacts: list[tuple[float, float, float, float]], im: float, ii: float,
                    mu: float, vx: float, vy: float, w: float) -> tuple[float, float, float]:
    """Sequential impulses on the module's ground contacts (friction first, as Box2D does;
    two points with Box2D's block solver); the solved (vx, vy, w)."""
    n = len(contacts)
    jn = [0.0] * n
    jt = [0.0] * n
    rns = [rx * ny - ry * nx for rx, ry, nx, ny in contacts]
    block = False
    if n == 2:  # Box2D's two-point block solver: both normal impulses at once, symmetric
        (r1x, r1y, n1x, n1y), (r2x, r2y, n2x, n2y) = contacts
        rn1, rn2 = rns
        k11 = im + ii * rn1 * rn1
        k22 = im + ii * rn2 * rn2
        k12 = im * (n1x * n2x + n1y * n2y) + ii * rn1 * rn2
        det = k11 * k22 - k12 * k12
        block = k11 * k11 < 1000.0 * det
    for _ in range(SOLVE_STEPS):
        vx, vy, w = _friction(contacts, jn, jt, im, ii, mu, vx, vy, w)
        if block:
            a1 = jn[0]
            a2 = jn[1]
            bx = (vx - w * r1y) * n1x + (vy + w * r1x) * n1y - (k11 * a1 + k12 * a2)
            by = (vx - w * r2y) * n2x + (vy + w * r2x) * n2y - (k12 * a1 + k22 * a2)
            x1, x2 = _block_impulses(a1, a2, bx, by, k11, k12, k22, det)
            d1 = x1 - a1
            d2 = x2 - a2
            jn[0] = x1
            jn[1] = x2
            vx += (d1 * n1x + d2 * n2x) * im
            vy += (d1 * n1y + d2 * n2y) * im
            w += (d1 * rn1 + d2 * rn2) * ii
            continue
        for j, (rx, ry, nx, ny) in enumerate(contacts):
            rn = rns[j]
            vn = (vx - w * ry) * nx + (vy + w * rx) * ny
            lam = -vn / (im + rn * rn * ii)
            new = jn[j] + lam
            if new < 0.0:
                new = 0.0
            lam = new - jn[j]
            jn[j] = new
            vx += lam * nx * im
            vy += lam * ny * im
            w += lam * rn * ii
    return vx, vy, w


def _friction(contacts: list[tuple[float, float, float, float]], jn: list[float],
              jt: list[float], im: float, ii: float, mu: float,
              vx: float, vy: float, w: float) -> tuple[float, float, float]:
    """One friction sweep over the contacts (Coulomb, capped at ``mu`` times the normal
    impulse); updates ``jt`` and returns the new (vx, vy, w)."""
    for j, (rx, ry, nx, ny) in enumerate(contacts):
        tx = ny
        ty = -nx
        rt = rx * ty - ry * tx
        vt = (vx - w * ry) * tx + (vy + w * rx) * ty
        lam = -vt / (im + rt * rt * ii)
        lim = mu * jn[j]
        new = jt[j] + lam
        if new > lim:
            new = lim
        elif new < -lim:
            new = -lim
        lam = new - jt[j]
        jt[j] = new
        vx += lam * tx * im
        vy += lam * ty * im
        w += lam * rt * ii
    return vx, vy, w


def _block_impulses(a1: float, a2: float, bx: float, by: float, k11: float, k12: float,
                    k22: float, det: float) -> tuple[float, float]:
    """Box2D's two-point block solve: the new normal impulses from the old (a1, a2)."""
    x1 = -(k22 * bx - k12 * by) / det
    x2 = -(k11 * by - k12 * bx) / det
    if not (x1 >= 0.0 and x2 >= 0.0):
        x1 = -bx / k11
        x2 = 0.0
        if not (x1 >= 0.0 and k12 * x1 + by >= 0.0):
            x1 = 0.0
            x2 = -by / k22
            if not (x2 >= 0.0 and k12 * x2 + bx >= 0.0):
                x1 = 0.0
                x2 = 0.0
                if not (bx >= 0.0 and by >= 0.0):
                    x1 = a1  # no solution: leave the impulses (Box2D gives up too)
                    x2 = a2
    return x1, x2

def landing_table(built: Any, spec: Any, p: Any) -> list[tuple]:
    """One row per built body for :func:`land_all`: the body, its kind, half extents, skin
    plus the ground's, mass and moment (``built`` a ``BuiltBody`` of ``spec``, ``p`` its
    ``PhysicsParams``)."""
    table = []
    for body, k in zip(built.bodies, built.node_of_body, strict=True):
        m = spec.nodes[k].module
        if m.kind == "rect":
            row = (RECT, 0.5 * m.width, 0.5 * m.height, p.skin + p.ground_skin)
        else:
            row = (CIRCLE, m.radius, m.radius, m.radius + p.ground_skin)
        table.append((body, *row, body.mass, body.moment))
    return table


def land_all(table: list[tuple], g: Ground, mu: float, slop: float, dt: float) -> int:
    """The landing pass over every module of a :func:`landing_table`, in Python, after one
    Chipmunk step (the compiled loop runs the same arithmetic in C); how many landed."""
    landed = 0
    for body, kind, hx, hy, rad, mass, moment in table:
        p = body.position
        v = body.velocity
        out = land(g, kind, hx, hy, rad, mass, moment, mu, slop, dt,
                   p.x, p.y, body.angle, v.x, v.y, body.angular_velocity)
        if out is not None:
            body.position = (out[0], out[1])
            body.angle = out[2]
            body.velocity = (out[3], out[4])
            body.angular_velocity = out[5]
            landed += 1
    return landed
