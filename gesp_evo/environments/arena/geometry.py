"""Small 2D geometry used to validate arenas and to check robots against walls, without PyBullet.

Everything in an arena that matters for a wheeled robot is a vertical prism, so overlap questions
reduce to the floor plane: oriented rectangles (walls, boxes, the robot footprint), discs
(cylinders) and convex polygons (the convex hull of a mesh). The separating-axis test answers
them exactly for convex shapes, which keeps validation free of a simulator connection.
"""

from __future__ import annotations

import math

import numpy as np


def rectangle(cx: float, cy: float, hx: float, hy: float, yaw: float) -> np.ndarray:
    """Corners (4, 2), counter-clockwise, of a rectangle of half extents ``hx``, ``hy`` centred
    at ``(cx, cy)`` and turned by ``yaw`` about the vertical."""
    c, s = math.cos(yaw), math.sin(yaw)
    local = np.array([[hx, hy], [-hx, hy], [-hx, -hy], [hx, -hy]], dtype=float)
    rot = np.array([[c, -s], [s, c]])
    return local @ rot.T + np.array([cx, cy])


def segment_rectangle(p1: tuple[float, float], p2: tuple[float, float], thickness: float
                      ) -> np.ndarray:
    """The floor footprint of a wall built on the segment ``p1 -> p2`` (no end caps)."""
    (x1, y1), (x2, y2) = p1, p2
    length = math.hypot(x2 - x1, y2 - y1)
    yaw = math.atan2(y2 - y1, x2 - x1)
    return rectangle((x1 + x2) / 2, (y1 + y2) / 2, length / 2, thickness / 2, yaw)


def _axes(poly: np.ndarray) -> np.ndarray:
    edges = np.roll(poly, -1, axis=0) - poly
    normals = np.stack([-edges[:, 1], edges[:, 0]], axis=1)
    norms = np.linalg.norm(normals, axis=1, keepdims=True)
    keep = norms[:, 0] > 1e-12
    return normals[keep] / norms[keep]


def convex_overlap(a: np.ndarray, b: np.ndarray, tol: float = 0.0) -> bool:
    """True when convex polygons ``a`` and ``b`` interpenetrate deeper than ``tol`` (m): along
    every separating-axis candidate they would have to move more than ``tol`` to come apart
    (a thin wall wholly inside a footprint counts as deep, not as its thickness)."""
    for axis in np.concatenate([_axes(a), _axes(b)]):
        pa, pb = a @ axis, b @ axis
        # how far one would have to move along this axis to separate them
        if min(pa.max() - pb.min(), pb.max() - pa.min()) <= tol:
            return False
    return True


def polygon_disc_overlap(poly: np.ndarray, centre: tuple[float, float], radius: float,
                         tol: float = 0.0) -> bool:
    """True when the convex polygon and the disc interpenetrate deeper than ``tol``."""
    c = np.asarray(centre, dtype=float)
    axes = list(_axes(poly))
    nearest = poly[np.argmin(np.linalg.norm(poly - c, axis=1))]
    d = nearest - c
    if np.linalg.norm(d) > 1e-12:
        axes.append(d / np.linalg.norm(d))
    for axis in axes:
        pp = poly @ axis
        pc = float(c @ axis)
        if min(pp.max() - (pc - radius), (pc + radius) - pp.min()) <= tol:
            return False
    return True


def point_in_convex(poly: np.ndarray, point: tuple[float, float], tol: float = 0.0) -> bool:
    """True when ``point`` lies inside the counter-clockwise convex polygon, deeper than ``tol``
    from every edge."""
    if len(poly) < 3:
        return False
    p = np.asarray(point, dtype=float)
    edges = np.roll(poly, -1, axis=0) - poly
    rel = p - poly
    lengths = np.linalg.norm(edges, axis=1)
    dist = (edges[:, 0] * rel[:, 1] - edges[:, 1] * rel[:, 0]) / np.maximum(lengths, 1e-12)
    return bool((dist > tol).all())


def convex_hull_2d(points: np.ndarray) -> np.ndarray:
    """Counter-clockwise convex hull (monotone chain) of points (n, 2)."""
    pts = sorted({(float(x), float(y)) for x, y in np.asarray(points, dtype=float)})
    if len(pts) <= 2:
        return np.asarray(pts, dtype=float)

    def cross(o: tuple[float, float], a: tuple[float, float], b: tuple[float, float]) -> float:
        return (a[0] - o[0]) * (b[1] - o[1]) - (a[1] - o[1]) * (b[0] - o[0])

    lower: list[tuple[float, float]] = []
    for p in pts:
        while len(lower) >= 2 and cross(lower[-2], lower[-1], p) <= 0:
            lower.pop()
        lower.append(p)
    upper: list[tuple[float, float]] = []
    for p in reversed(pts):
        while len(upper) >= 2 and cross(upper[-2], upper[-1], p) <= 0:
            upper.pop()
        upper.append(p)
    return np.asarray(lower[:-1] + upper[:-1], dtype=float)
