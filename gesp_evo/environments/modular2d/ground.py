"""The 2D world's ground: the terrain's surface as Chipmunk polygons, built once and moved per episode.

The terrain polyline becomes filled quads under each surface piece (exactly collinear runs
merged, so no module lands on a seam); ``StaticGround`` builds them once per env and moves them
into each episode's fresh space (``Modular2DEnv.reuse_ground``), which gives the same
trajectories as building them anew (``add_ground``) at a fraction of a reset's cost.
"""

from __future__ import annotations

import math

import pymunk

from gesp_evo.environments.modular2d.builder import (
    GROUND_FILTER,
    GROUND_TYPE,
    PhysicsParams,
    add_raw,
    shape_props,
)
from gesp_evo.environments.modular2d.terrain import Terrain

try:  # Chipmunk's C calls, as the builder makes them
    from pymunk._chipmunk_cffi import lib as _cp
except ImportError:  # pragma: no cover
    _cp = None


def surface_pieces(points) -> list[tuple[float, float, float, float]]:
    """The non-vertical pieces of a polyline with exactly collinear runs merged.

    Merging changes no point of the surface (the paper's flat start pad becomes one piece instead
    of 20). It matters because a module landing across the junction of two filled quads can
    touch the corner of the next quad and get a tilted contact normal, a sideways kick that
    Box2D's edges (with continuous collision, so no deep penetration) do not give.
    """
    pieces: list[list[float]] = []
    for i in range(len(points) - 1):
        x0, y0 = float(points[i][0]), float(points[i][1])
        x1, y1 = float(points[i + 1][0]), float(points[i + 1][1])
        if x1 <= x0:
            continue  # a riser: the side of the next quad
        if pieces:
            px0, py0, px1, py1 = pieces[-1]
            if px1 == x0 and py1 == y0 and (px1 - px0) * (y1 - py0) == (py1 - py0) * (x1 - px0):
                pieces[-1] = [px0, py0, x1, y1]
                continue
        pieces.append([x0, y0, x1, y1])
    return [(p[0], p[1], p[2], p[3]) for p in pieces]


def ground_polygons(terrain: Terrain) -> list[list[tuple[float, float]]]:
    """Convex polygons that fill the ground under the surface, top edges exactly on it.

    Consecutive pieces are merged while the surface bends downwards (slopes not increasing),
    since the region under such a stretch is convex; a valley starts a new polygon. This halves
    the shape count of the paper's terrain (faster resets, fewer junction corners) without
    moving any surface point. Each polygon reaches ``fill_depth`` below its lowest point.
    """
    polys: list[list[tuple[float, float]]] = []
    chain: list[tuple[float, float]] = []
    slope = math.inf

    def close() -> None:
        if len(chain) >= 2:
            bottom = min(y for _, y in chain) - terrain.fill_depth
            polys.append([*chain, (chain[-1][0], bottom), (chain[0][0], bottom)])

    for x0, y0, x1, y1 in surface_pieces(terrain.points):
        k = (y1 - y0) / (x1 - x0)
        if chain and chain[-1] == (x0, y0) and k <= slope:
            chain.append((x1, y1))
        else:
            close()
            chain = [(x0, y0), (x1, y1)]
        slope = k
    close()
    return polys


_GROUND_CACHE: dict[int, tuple[Terrain, list[list[tuple[float, float]]]]] = {}


def ground_shapes(body: pymunk.Body, terrain: Terrain, params: PhysicsParams) -> list[pymunk.Poly]:
    """The ground's filled convex polygons (see :func:`ground_polygons`) on a static ``body``,
    not yet in any space.

    The filling reaches ``fill_depth`` below the surface, so a module moving fast enough to
    cross a thin segment in one step still lands inside solid ground and is pushed back up.
    Vertical risers are the side of the next polygon.
    """
    hit = _GROUND_CACHE.get(id(terrain))
    if hit is None or hit[0] is not terrain:
        hit = _GROUND_CACHE[id(terrain)] = (terrain, ground_polygons(terrain))
        if len(_GROUND_CACHE) > 64:
            _GROUND_CACHE.pop(next(iter(_GROUND_CACHE)))
    shapes = [pymunk.Poly(body, verts, radius=params.ground_skin) for verts in hit[1]]
    for quad in shapes:
        shape_props(quad, terrain.friction, GROUND_FILTER, GROUND_TYPE)
    return shapes


def add_ground(space: pymunk.Space, terrain: Terrain, params: PhysicsParams) -> list[pymunk.Poly]:
    """Fill the ground below the terrain polyline (:func:`ground_shapes`) on the space's own
    static body. ``Modular2DEnv`` instead builds its ground once and moves it from space to
    space (see :class:`StaticGround`)."""
    shapes = ground_shapes(space.static_body, terrain, params)
    space.add(*shapes)
    return shapes


class StaticGround:
    """A terrain's ground shapes on their own static body, built once and moved into each new
    space (why: creating ~100 pymunk polygons was the largest cost of a reset, more than the
    simulation of a short evaluation).

    Each episode still gets a fresh space (see the module docstring): the shapes are removed
    from the previous space and added to the new one in the same order, so they get the same
    shape ids and the same broad-phase order as freshly built ones, and the trajectories are
    bit-identical. The moves go straight to Chipmunk (:func:`add_raw`): pymunk's Python
    bookkeeping for ~100 shapes in and out cost more than the rest of a reset. A space that is
    freed while it holds them would detach them from their body, so :meth:`release` takes them
    out first.
    """

    __slots__ = ("terrain", "body", "shapes", "_space")

    def __init__(self, terrain: Terrain, params: PhysicsParams) -> None:
        self.terrain = terrain
        self.body = pymunk.Body(body_type=pymunk.Body.STATIC)
        self.shapes = ground_shapes(self.body, terrain, params)
        self._space: pymunk.Space | None = None

    def move_to(self, space: pymunk.Space) -> None:
        """Take the ground out of the space holding it (if any) and put it into ``space``."""
        self.release()
        add_raw(space, [self.body], [q._shape for q in self.shapes] if _cp else self.shapes, [])
        self._space = space

    @property
    def space(self) -> pymunk.Space | None:
        """The space holding the ground now (pymunk's own ``body.space`` does not know: the
        moves bypass its registry)."""
        return self._space

    def release(self) -> None:
        """Take the ground out of the space holding it (call before dropping that space)."""
        old, self._space = self._space, None
        if old is None:
            return
        if _cp is None:  # pragma: no cover
            old.remove(self.body, *self.shapes)
            return
        h = old._space
        for shape in self.shapes:
            _cp.cpSpaceRemoveShape(h, shape._shape)
        _cp.cpSpaceRemoveBody(h, self.body._body)
