"""Random creatures for tests and benchmarks (not an encoding: no genome, no mutation).

Bodies are grown one module at a time on a random free site of a random module, with module
and oscillator parameters drawn from the ranges of the paper's L-System (docs/modular2d.md, "Modules"), then
put in depth-first pre-order. With ``all_built=True`` a candidate child that the build-time
pruning rule would drop is redrawn, so a body of ``n`` modules really builds ``n`` bodies
(benchmarks then measure what they claim to).
"""

from __future__ import annotations

import math

import numpy as np

from gesp_evo.environments.modular2d.body import (
    SITES,
    BodySpec,
    ModuleParams,
    Node,
    Oscillator,
)
from gesp_evo.environments.modular2d.geometry import PRUNE_HEIGHT, Pose, attach, is_pruned

N_SYMBOLS = 8


def random_module(rng: np.random.Generator, kind: str | None = None) -> ModuleParams:
    """A module within the paper's mutation limits (a quarter of rectangles keep the initial,
    below-limit 0.2 x 0.8 shape, as the whole initial population did)."""
    kind = kind or ("rect" if rng.random() < 0.5 else "circle")
    if kind == "rect":
        if rng.random() < 0.25:
            w, h = 0.2, 0.8
        else:
            w, h = rng.uniform(0.5, 1.0), rng.uniform(0.5, 1.0)
        return ModuleParams("rect", width=float(w), height=float(h),
                            angle=float(rng.uniform(0.0, math.pi)))
    return ModuleParams("circle", radius=float(rng.uniform(0.25, 0.5)),
                        angle=float(rng.uniform(math.pi / 4, 2 * math.pi)))


def random_oscillator(rng: np.random.Generator) -> Oscillator:
    """Initial-population ranges: offsets in (-pi, pi) drive some joints into limits."""
    return Oscillator(
        amplitude=float(rng.uniform(0, 1)),
        phase=float(rng.uniform(-1, 1)),
        frequency=float(rng.uniform(-0.1, 0.1)),
        offset=float(rng.uniform(-math.pi, math.pi)),
    )


def random_body(
    rng: np.random.Generator,
    n_modules: int,
    *,
    all_built: bool = True,
    spawn: tuple[float, float] = (5.0, 7.0),
    max_tries: int = 200,
) -> BodySpec:
    """A random tree of ``n_modules`` modules (root: a rectangle) with 8 shared oscillators.

    Raises ValueError if ``all_built`` and no unpruned placement is found in ``max_tries``.
    """
    if n_modules < 1:
        raise ValueError("n_modules must be >= 1")
    mods = [random_module(rng, "rect")]
    parents = [-1]
    sites: list[str | None] = [None]
    poses = [Pose(spawn[0], spawn[1], 0.0)]
    free = [list(SITES)]
    symbols = [0]
    tries = 0
    while len(mods) < n_modules:
        open_nodes = [i for i, f in enumerate(free) if f]
        if not open_nodes or tries > max_tries:
            raise ValueError(f"could not grow a body of {n_modules} modules")
        p = open_nodes[int(rng.integers(len(open_nodes)))]
        site = free[p][int(rng.integers(len(free[p])))]
        child = random_module(rng)
        pose = attach(poses[p], mods[p], site, child).child
        if all_built and is_pruned(child, pose, PRUNE_HEIGHT):
            tries += 1
            continue
        free[p].remove(site)
        mods.append(child)
        parents.append(p)
        sites.append(site)
        poses.append(pose)
        free.append(list(SITES))
        symbols.append(int(rng.integers(N_SYMBOLS)))
    # depth-first pre-order, children in site order
    children: dict[int, list[int]] = {i: [] for i in range(len(mods))}
    for i in range(1, len(mods)):
        children[parents[i]].append(i)
    order: list[int] = []
    stack = [0]
    while stack:
        i = stack.pop()
        order.append(i)
        kids = sorted(children[i], key=lambda c: SITES.index(sites[c]))
        stack.extend(reversed(kids))
    new_index = {old: k for k, old in enumerate(order)}
    nodes = tuple(
        Node(
            mods[old],
            parent=-1 if parents[old] < 0 else new_index[parents[old]],
            site=sites[old],
            oscillator=symbols[old],
        )
        for old in order
    )
    oscillators = tuple(random_oscillator(rng) for _ in range(N_SYMBOLS))
    return BodySpec(nodes, oscillators)
