"""Rebuild the original experiment's initial L-System population for a seed, RNG-exactly.

The original seeds Python's global ``random`` module and then draws, in this order (docs/encodings.md,
"The original's initial population"):

1. the shared module list: 8 modules (4 rectangles, then 4 circles), each creating one
   ``Controller()`` that draws ``uniform(0, 1)``, ``uniform(-1, 1)``, ``uniform(-0.1, 0.1)`` and
   ``uniform(-pi, pi)`` for amplitude, phase, frequency and offset;
2. for each individual, 8 ``Rule()`` in symbol order. A rule draws ``n = randint(0, k)`` where
   ``k`` is the number of sites its module offers (3 for rectangles, 0 for circles: see
   ``SITES_PER_KIND``); then per child ``choice(free sites)`` (the free
   list starts in enum order left, right, top and loses the chosen site), ``choice(range(8))``
   for the child symbol, and an unused ``randint(0, 3)``.

We replay exactly these calls on a private ``random.Random(seed)``, never the global one, so the
draws are the same Mersenne-Twister words consumed the same way (``randint``/``choice`` go
through ``_randbelow``, which may consume several words; ``uniform(a, b)`` is
``a + (b - a) * random()``). All individuals share one module list, whose boxes are the
unclamped 0.2 x 0.8 ones, so the genomes are marked ``original_quirks``.
"""

from __future__ import annotations

import math
import random

from gesp_evo.encodings.lsystem import (
    N_SYMBOLS,
    SYMBOL_KINDS,
    LSystemGenome,
    Rule,
    initial_module,
)
from gesp_evo.environments.modular2d.body import SITES, Oscillator

#: Sites per module kind seen by the original's ``Rule()``. ``Circular2D`` never sets its
#: ``connection_type``, so its ``available`` list is empty and a circle rule draws
#: ``randint(0, 0)`` (still one draw) and has no children. Only this reading reproduces the
#: seed-2 reference tree sizes (30 of 30; with 3 circle sites, 3 of 30).
SITES_PER_KIND = {"rect": len(SITES), "circle": 0}


def _controller(rnd: random.Random) -> Oscillator:
    amplitude = rnd.uniform(0, 1)
    phase = rnd.uniform(-1, 1)
    frequency = rnd.uniform(-0.1, 0.1)
    offset = rnd.uniform(-math.pi, math.pi)
    return Oscillator(amplitude, phase, frequency, offset)


def _rule(rnd: random.Random, n_sites: int) -> Rule:
    n_children = rnd.randint(0, n_sites)
    free = list(SITES[:n_sites])
    children = []
    for _ in range(n_children):
        site = rnd.choice(free)
        symbol = rnd.choice(range(N_SYMBOLS))
        rnd.randint(0, 3)  # the unused ``theta``; drawn, so it must be consumed here too
        free.remove(site)
        children.append((site, symbol))
    return tuple(children)


def reference_initial_population(
    seed: int, size: int = 100, *, sites_per_kind: dict[str, int] | None = None
) -> list[LSystemGenome]:
    """The original's initial population for ``seed`` (first ``size`` individuals).

    ``sites_per_kind`` overrides how many sites each module kind offers to ``Rule()``; it exists
    to test hypotheses about the original against reference data and is normally left alone.
    """
    per_kind = SITES_PER_KIND if sites_per_kind is None else sites_per_kind
    rnd = random.Random(seed)
    oscillators = tuple(_controller(rnd) for _ in range(N_SYMBOLS))
    modules = tuple(initial_module(i) for i in range(N_SYMBOLS))
    population = []
    for _ in range(size):
        rules = tuple(_rule(rnd, per_kind[SYMBOL_KINDS[r]]) for r in range(N_SYMBOLS))
        population.append(LSystemGenome(modules, oscillators, rules, original_quirks=True))
    return population
