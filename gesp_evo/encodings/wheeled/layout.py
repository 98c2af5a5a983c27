"""The wheeled genome's layout repair: a sketch of parts made into a RobotSpec that builds and stands.

``decode`` does, in this order:

1. Wheels are capped at ``L/2 - 0.02`` in radius (so the wheel set can still slide, step 4).
   Every side gets at least one wheel (skid steering needs both) and at most as many as fit
   at the minimum radius (3 for every allowed length): a surplus wheel, the highest-numbered
   first, moves to the other side.
2. On each side the wheels stay inside the chassis length (no wheel sticks out in front or
   behind, which keeps the footprint small enough for every shipped start pose) and apart by
   4 mm; when their diameters do not fit, the largest are shrunk first (water-filling).
   Wanted positions are then resolved in order along the side with a forward pass (push
   forward past the previous wheel) and a backward pass (pull back inside the front end),
   which keeps the order and meets every bound whenever the radii fit.
3. Wheels hang from the chassis sides, 4 mm clear of them, with their axles along y, so no
   wheel is inside the chassis. The ride height is the larger of the biggest radius and
   ``height/2 + 1 cm``; every wheel's axle is lowered so its tread touches the floor, so the
   chassis is always at least 1 cm clear of the floor and every wheel carries load.
4. Standing: the centre of mass (chassis, wheels, caster) must lie at least 1 cm inside the
   convex hull of the floor contacts. If the wheels alone do not achieve that, a passive
   caster (a frictionless ball) goes under the chassis at the first candidate spot that does
   (rear centre, front centre, the four corners, the two side centres); if no spot is enough
   (all wheels on one line through the centre of mass), the whole wheel set slides along x by
   the smallest multiple of 2.5 mm that makes one work; failing that too (two wheels on a
   diagonal near the chassis ends), each side's wheels move together half-way, then all the
   way, towards the mean of all wheels, which turns the diagonal into a line across the
   chassis that a caster at one end completes.
5. Sensors sit 1 mm outside the outline point their gene names (a ray starting inside the own
   body would hit it first and read nothing). A point within 1 cm of a wheel's top view is
   moved along the outline to the nearest free one (the front and back faces always have
   one), and a sensor whose fan of rays would cross a wheel (rays do not see their own robot,
   so a wheel in the way would blind it) has its yaw halved towards the normal until clear.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Protocol

import numpy as np

from gesp_evo.encodings.wheeled.genes import HEIGHT, SIDES, WHEEL_RADIUS, SensorGene, WheelGene
from gesp_evo.environments.arena import geometry
from gesp_evo.environments.arena.robot import DistanceSensorSpec, RobotSpec, WheelSpec

WHEEL_WIDTH = 0.01

WHEEL_MASS = 0.02

#: gap between a chassis side and the inner face of its wheels
WHEEL_GAP = 0.004

#: gap between neighbouring wheels on one side
WHEEL_SPACING = 0.004

#: the chassis bottom stays this far above the floor
FLOOR_CLEARANCE = 0.01

#: the centre of mass stays this far inside the contact polygon
STABILITY_MARGIN = 0.01

CASTER_RADIUS = 0.0125

CASTER_MASS = 0.017

#: a sensor mount keeps this distance from every wheel's top view
SENSOR_CLEARANCE = 0.01

#: chassis mass per m^2 of top area (the default 0.20 x 0.15 m chassis weighs 0.35 kg)
CHASSIS_DENSITY = 0.35 / (0.20 * 0.15)


class Sketch(Protocol):
    """What the repair reads of a genome (``WheeledGenome`` is one)."""

    @property
    def length(self) -> float: ...
    @property
    def width(self) -> float: ...
    @property
    def wheels(self) -> Sequence[WheelGene]: ...
    @property
    def sensors(self) -> Sequence[SensorGene]: ...


# -- decoding ------------------------------------------------------------------------------------
def side_capacity(length: float) -> int:
    """Most wheels one side of a chassis of ``length`` holds at the minimum radius."""
    r = WHEEL_RADIUS[0]
    return int(math.floor((length + WHEEL_SPACING) / (2 * r + WHEEL_SPACING) + 1e-9))


def _assign_sides(genes: Sequence[WheelGene], cap: int) -> list[str]:
    sides = [g.side for g in genes]
    for _ in range(len(sides)):  # each move fixes one violation; this bounds the loop
        count = {s: sides.count(s) for s in SIDES}
        full = next((s for s in SIDES if count[s] > cap), None)
        empty = next((s for s in SIDES if count[s] == 0), None)
        if full is None and empty is None:
            break
        src = full if full is not None else ("right" if empty == "left" else "left")
        i = max(k for k, s in enumerate(sides) if s == src)  # the highest-numbered moves
        sides[i] = "right" if src == "left" else "left"
    return sides


def _fit_radii(radii: list[float], length: float) -> list[float]:
    """Shrink the largest radii first until the wheels fit along ``length``."""
    n = len(radii)
    spare = length - (n - 1) * WHEEL_SPACING

    def need(cap: float) -> float:
        return sum(2 * min(r, cap) for r in radii)

    if need(max(radii)) <= spare:
        return list(radii)
    lo, hi = WHEEL_RADIUS[0], max(radii)
    for _ in range(60):
        mid = (lo + hi) / 2
        if need(mid) <= spare:
            lo = mid
        else:
            hi = mid
    return [min(r, lo) for r in radii]


def _place(wanted: list[float], radii: list[float], length: float) -> list[float]:
    """Positions in wanted order, apart by their radii plus spacing, inside the length."""
    order = sorted(range(len(wanted)), key=lambda k: (wanted[k], k))
    xs = [0.0] * len(wanted)
    prev: int | None = None
    for k in order:
        x = max(wanted[k], -length / 2 + radii[k])
        if prev is not None:
            x = max(x, xs[prev] + radii[prev] + radii[k] + WHEEL_SPACING)
        xs[k] = x
        prev = k
    nxt: int | None = None
    for k in reversed(order):
        x = min(xs[k], length / 2 - radii[k])
        if nxt is not None:
            x = min(x, xs[nxt] - radii[nxt] - radii[k] - WHEEL_SPACING)
        xs[k] = x
        nxt = k
    return xs


def _margin(points: np.ndarray, com: np.ndarray) -> float:
    """Signed distance of ``com`` inside the convex hull of ``points`` (negative outside)."""
    hull = geometry.convex_hull_2d(points)
    if len(hull) < 3:
        return -math.inf
    edges = np.roll(hull, -1, axis=0) - hull
    rel = com - hull
    lengths = np.maximum(np.linalg.norm(edges, axis=1), 1e-12)
    return float(((edges[:, 0] * rel[:, 1] - edges[:, 1] * rel[:, 0]) / lengths).min())


def stability_margin(robot: RobotSpec) -> float:
    """How far (m) the centre of mass lies inside the floor-contact polygon (negative outside):
    what ``decode`` keeps at or above ``STABILITY_MARGIN``."""
    pts = [(w.position[0], w.position[1]) for w in robot.wheels]
    masses = [robot.chassis_mass] + [w.mass for w in robot.wheels]
    xy = [(0.0, 0.0)] + pts
    if robot.caster:
        pts.append((robot.caster_position[0], robot.caster_position[1]))
        masses.append(CASTER_MASS)
        xy.append((robot.caster_position[0], robot.caster_position[1]))
    com = np.average(np.asarray(xy, dtype=float), axis=0, weights=masses)
    return _margin(np.asarray(pts, dtype=float), com)


def _caster_spots(length: float, width: float) -> list[tuple[float, float]]:
    ex = length / 2 - CASTER_RADIUS - 0.002
    ey = width / 2 - CASTER_RADIUS - 0.002
    return [(-ex, 0.0), (ex, 0.0), (-ex, ey), (-ex, -ey), (ex, ey), (ex, -ey), (0.0, ey),
            (0.0, -ey)]


def _stand_shifted(xs: list[float], ys: list[float], radii: list[float], length: float,
                   width: float, chassis_mass: float
                   ) -> tuple[float, float, tuple[float, float] | None]:
    """(margin, shift of the wheel set along x, caster spot or None): the first shift (0, then
    +-2.5 mm, +-5 mm, ...) whose best caster choice (none first) reaches the margin, else the
    best seen."""
    lo = max(-length / 2 + r - x for x, r in zip(xs, radii, strict=True))
    hi = min(length / 2 - r - x for x, r in zip(xs, radii, strict=True))
    step = 0.0025
    shifts = [0.0]
    for k in range(1, int(max(-lo, hi) / step) + 1):
        shifts += [s for s in (k * step, -k * step) if lo - 1e-12 <= s <= hi + 1e-12]
    wheel_xy = np.column_stack([xs, ys])
    masses = np.array([chassis_mass] + [WHEEL_MASS] * len(xs))
    best: tuple[float, float, tuple[float, float] | None] = (-math.inf, 0.0, None)
    for dx in shifts:
        pts = wheel_xy + np.array([dx, 0.0])
        all_xy = np.vstack([[0.0, 0.0], pts])
        com = np.average(all_xy, axis=0, weights=masses)
        m = _margin(pts, com)
        if m >= STABILITY_MARGIN:
            return m, dx, None
        if m > best[0]:
            best = (m, dx, None)
        for spot in _caster_spots(length, width):
            c_xy = np.vstack([all_xy, spot])
            c_com = np.average(c_xy, axis=0, weights=np.append(masses, CASTER_MASS))
            mc = _margin(np.vstack([pts, spot]), c_com)
            if mc >= STABILITY_MARGIN:
                return mc, dx, spot
            if mc > best[0]:
                best = (mc, dx, spot)
    return best


def _stand(xs: list[float], ys: list[float], radii: list[float], length: float, width: float,
           chassis_mass: float) -> tuple[list[float], tuple[float, float] | None]:
    """Wheel positions along x and the caster spot (or None) that make the body stand.

    First the layout as placed, shifted as a whole if need be. If that is not enough (two
    wheels on a diagonal through the centre of mass, close to the chassis ends), each side's
    group of wheels is moved rigidly towards the mean of all wheels, half-way and then all the
    way, which turns the diagonal into a line across the chassis that a caster at one end
    completes into a wide triangle.
    """
    mean = sum(xs) / len(xs)
    best: tuple[float, list[float], tuple[float, float] | None] = (-math.inf, xs, None)
    for pull in (0.0, 0.5, 1.0):
        moved = list(xs)
        if pull:
            for side_y in {math.copysign(1.0, y) for y in ys}:
                idx = [i for i, y in enumerate(ys) if math.copysign(1.0, y) == side_y]
                lo = max(-length / 2 + radii[i] - xs[i] for i in idx)
                hi = min(length / 2 - radii[i] - xs[i] for i in idx)
                group = sum(xs[i] for i in idx) / len(idx)
                d = min(max(pull * (mean - group), lo), hi)
                for i in idx:
                    moved[i] = xs[i] + d
        m, dx, spot = _stand_shifted(moved, ys, radii, length, width, chassis_mass)
        shifted = [x + dx for x in moved]
        if m >= STABILITY_MARGIN:
            return shifted, spot
        if m > best[0]:
            best = (m, shifted, spot)
    return best[1], best[2]  # pragma: no cover - every allowed layout stands (tests check)


def _outline_point(s: float, length: float, width: float) -> tuple[float, float, float]:
    """(x, y, outward normal angle) of the perimeter fraction ``s`` (from the front centre,
    counter-clockwise)."""
    hx, hy = length / 2, width / 2
    d = (s % 1.0) * 2 * (length + width)
    for dx, x0, y0, ux, uy, normal in (
        (hy, hx, 0.0, 0.0, 1.0, 0.0),  # front, upper half
        (length, hx, hy, -1.0, 0.0, math.pi / 2),  # left
        (width, -hx, hy, 0.0, -1.0, math.pi),  # back
        (length, -hx, -hy, 1.0, 0.0, -math.pi / 2),  # right
        (hy, hx, -hy, 0.0, 1.0, 0.0),  # front, lower half
    ):
        if d <= dx:
            return x0 + ux * d, y0 + uy * d, normal
        d -= dx
    return hx, 0.0, 0.0


def _rect_distance(px: float, py: float, rect: tuple[float, float, float, float]) -> float:
    x0, x1, y0, y1 = rect
    dx = max(x0 - px, 0.0, px - x1)
    dy = max(y0 - py, 0.0, py - y1)
    return math.hypot(dx, dy)


def _segment_hits_rect(p: np.ndarray, q: np.ndarray, rect: tuple[float, float, float, float]
                       ) -> bool:
    """Liang-Barsky: does the segment p -> q cross the axis-aligned rectangle?"""
    x0, x1, y0, y1 = rect
    t0, t1 = 0.0, 1.0
    d = q - p
    for pk, qk in ((-d[0], p[0] - x0), (d[0], x1 - p[0]), (-d[1], p[1] - y0), (d[1], y1 - p[1])):
        if abs(pk) < 1e-15:
            if qk < 0:
                return False
            continue
        t = qk / pk
        if pk < 0:
            t0 = max(t0, t)
        else:
            t1 = min(t1, t)
        if t0 > t1:
            return False
    return True


def _rays_clear(sensor: DistanceSensorSpec, rects: list[tuple[float, float, float, float]]
                ) -> bool:
    p = np.asarray(sensor.position[:2], dtype=float)
    for d in sensor.ray_directions():
        q = p + sensor.range * d[:2]
        if any(_segment_hits_rect(p, q, r) for r in rects):
            return False
    return True


def decode_wheeled(g: Sketch) -> RobotSpec:
    """The ``RobotSpec`` of a wheeled genome (the repair steps are in the module docstring)."""
    L, W = g.length, g.width
    r_cap = L / 2 - 0.02
    radii = [min(w.radius, r_cap) for w in g.wheels]
    sides = _assign_sides(g.wheels, side_capacity(L))
    xs = [0.0] * len(g.wheels)
    for side in SIDES:
        idx = [i for i, s in enumerate(sides) if s == side]
        fitted = _fit_radii([radii[i] for i in idx], L)
        for i, r in zip(idx, fitted, strict=True):
            radii[i] = r
        wanted = [g.wheels[i].position * (L / 2 - radii[i]) for i in idx]
        for i, x in zip(idx, _place(wanted, [radii[i] for i in idx], L), strict=True):
            xs[i] = x
    y_wheel = W / 2 + WHEEL_GAP + WHEEL_WIDTH / 2
    ys = [y_wheel if s == "left" else -y_wheel for s in sides]
    chassis_mass = CHASSIS_DENSITY * L * W
    xs, caster = _stand(xs, ys, radii, L, W, chassis_mass)
    ride = max(max(radii), HEIGHT / 2 + FLOOR_CLEARANCE)
    wheels = tuple(WheelSpec(position=(x, y, r - ride), radius=r, width=WHEEL_WIDTH,
                             mass=WHEEL_MASS) for x, y, r in zip(xs, ys, radii, strict=True))
    rects = [(x - r, x + r, y - WHEEL_WIDTH / 2, y + WHEEL_WIDTH / 2)
             for x, y, r in zip(xs, ys, radii, strict=True)]

    def free(s: float) -> bool:
        px, py, _ = _outline_point(s, L, W)
        return all(_rect_distance(px, py, r) >= SENSOR_CLEARANCE for r in rects)

    sensors = []
    delta = 0.002
    for sg in g.sensors:
        s = sg.outline
        for k in range(int(1 / delta) + 1):
            hit = next((c for c in (s + k * delta, s - k * delta) if free(c)), None)
            if hit is not None:
                s = hit
                break
        px, py, normal = _outline_point(s, L, W)
        pos = (px + 0.001 * math.cos(normal), py + 0.001 * math.sin(normal), 0.0)
        yaw_off = sg.yaw
        spec = DistanceSensorSpec(position=pos, yaw=normal + yaw_off, range=sg.range)
        for _ in range(30):
            if _rays_clear(spec, rects):
                break
            yaw_off /= 2
            spec = DistanceSensorSpec(position=pos, yaw=normal + yaw_off, range=sg.range)
        sensors.append(spec)
    return RobotSpec(
        chassis_size=(L, W, HEIGHT), chassis_mass=chassis_mass, wheels=wheels,
        sensors=tuple(sensors), caster=caster is not None,
        caster_position=caster if caster is not None else (-0.08, 0.0),
        caster_radius=CASTER_RADIUS,
    )


def sensors_clear(robot: RobotSpec) -> bool:
    """True when every sensor is 1 cm clear of every wheel's top view and no ray crosses a
    wheel (what ``decode`` guarantees; tests hold it to that)."""
    rects = [(w.position[0] - w.radius, w.position[0] + w.radius,
              w.position[1] - w.width / 2, w.position[1] + w.width / 2) for w in robot.wheels]
    for s in robot.sensors:
        if any(_rect_distance(s.position[0], s.position[1], r) < SENSOR_CLEARANCE - 0.0011
               for r in rects):
            return False
        if not _rays_clear(s, rects):
            return False
    return True
