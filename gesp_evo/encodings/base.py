"""The genome contract shared by every body encoding, plus small helpers they all use.

A genome is an immutable value: ``mutate`` returns a new genome and never touches the old one, so
a learner can keep parents and children side by side without defensive copies, and a genome that
was stored (``to_dict``) is exactly the one that was evaluated. ``decode`` is a pure function of
the genome, so the simulator can redo it at every evaluation (as the original did) and two workers
always build the same body.

Randomness comes only from the ``numpy.random.Generator`` passed in; nothing here touches a global
random state, which is what makes runs reproducible from one ``SeedSequence``.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any, ClassVar, Protocol, TypeVar, runtime_checkable

import numpy as np

from gesp_evo.environments.modular2d.body import BodySpec, ModuleParams, Oscillator
from gesp_evo.errors import EncodingError

G = TypeVar("G", bound="Genome")


@runtime_checkable
class Genome(Protocol):
    """What learners and the experiment layer may rely on (docs/encodings.md, "The genome contract").

    ``kind`` names the encoding in stored records, so ``genome_from_dict`` can rebuild any genome.
    """

    kind: ClassVar[str]

    @classmethod
    def random(cls: type[G], rng: np.random.Generator) -> G: ...

    def mutate(self: G, rng: np.random.Generator) -> G: ...

    def decode(self) -> BodySpec: ...

    def to_dict(self) -> dict[str, Any]: ...

    @classmethod
    def from_dict(cls: type[G], d: Mapping[str, Any]) -> G: ...


# -- shape and oscillator limits (docs/modular2d.md, "Modules") ---------------------------------
RECT_SIZE = (0.5, 1.0)  # width and height
RECT_ANGLE = (0.0, math.pi)
CIRCLE_RADIUS = (0.25, 0.5)
CIRCLE_ANGLE = (math.pi / 4, 2 * math.pi)
AMPLITUDE = (0.0, 1.0)
PHASE = (-1.0, 1.0)
FREQUENCY = (-0.1, 0.1)
OFFSET_INIT = (-math.pi, math.pi)
#: The depth limit (7 rewriting passes, root at depth 0) shared by all 2D encodings.
DEPTH_LIMIT = 7


def clamp(x: float, bounds: tuple[float, float]) -> float:
    """Clamp like the original's ``limitWH``/``minMax`` (upper test first, then lower)."""
    lo, hi = bounds
    if x > hi:
        return hi
    if x < lo:
        return lo
    return x


def clamp_module(m: ModuleParams) -> ModuleParams:
    """Apply the shape limits (the original does this on every ``mutate`` call)."""
    if m.kind == "rect":
        return ModuleParams(
            "rect",
            width=clamp(m.width, RECT_SIZE),
            height=clamp(m.height, RECT_SIZE),
            angle=clamp(m.angle, RECT_ANGLE),
        )
    return ModuleParams(
        "circle", radius=clamp(m.radius, CIRCLE_RADIUS), angle=clamp(m.angle, CIRCLE_ANGLE)
    )


def clamp_oscillator(o: Oscillator, module_angle: float) -> Oscillator:
    """Apply the oscillator limits; the offset range follows the module's angle."""
    half = module_angle / 2
    return Oscillator(
        amplitude=clamp(o.amplitude, AMPLITUDE),
        phase=clamp(o.phase, PHASE),
        frequency=clamp(o.frequency, FREQUENCY),
        offset=clamp(o.offset, (-half, half)),
    )


def random_module(kind: str, rng: np.random.Generator) -> ModuleParams:
    """A module drawn uniformly inside the limits (used where the original had no fixed start)."""
    if kind == "rect":
        return ModuleParams(
            "rect",
            width=float(rng.uniform(*RECT_SIZE)),
            height=float(rng.uniform(*RECT_SIZE)),
            angle=float(rng.uniform(*RECT_ANGLE)),
        )
    return ModuleParams(
        "circle", radius=float(rng.uniform(*CIRCLE_RADIUS)), angle=float(rng.uniform(*CIRCLE_ANGLE))
    )


def random_oscillator(
    rng: np.random.Generator, module_angle: float | None = None
) -> Oscillator:
    """Uniform draws in the order amplitude, phase, frequency, offset.

    With ``module_angle`` the offset is drawn inside its clamp ``[-a/2, a/2]``; without it, from
    the original's ``U(-pi, pi)``, which drives about half of the initial joints into their
    limits.
    """
    amplitude = float(rng.uniform(*AMPLITUDE))
    phase = float(rng.uniform(*PHASE))
    frequency = float(rng.uniform(*FREQUENCY))
    if module_angle is None:
        offset = float(rng.uniform(*OFFSET_INIT))
    else:
        offset = float(rng.uniform(-module_angle / 2, module_angle / 2))
    return Oscillator(amplitude, phase, frequency, offset)


def mutate_module(
    m: ModuleParams,
    rng: np.random.Generator,
    rate: float,
    sigma: float,
) -> ModuleParams:
    """Each shape parameter moves by ``N(0, sigma)`` with probability ``rate`` (the angle by
    ``N(0, sigma*pi)``), then the limits apply. One uniform draw per parameter is made whether
    or not it mutates, so the number of draws does not depend on the outcome."""
    if m.kind == "rect":
        w, h, a = m.width, m.height, m.angle
        if rng.random() < rate:
            w = w + float(rng.normal(0.0, sigma))
        if rng.random() < rate:
            h = h + float(rng.normal(0.0, sigma))
        if rng.random() < rate:
            a = a + float(rng.normal(0.0, sigma * math.pi))
        return clamp_module(ModuleParams("rect", width=w, height=h, angle=a))
    r, a = m.radius, m.angle
    if rng.random() < rate:
        r = r + float(rng.normal(0.0, sigma))
    if rng.random() < rate:
        a = a + float(rng.normal(0.0, sigma * math.pi))
    return clamp_module(ModuleParams("circle", radius=r, angle=a))


def mutate_oscillator(
    o: Oscillator,
    rng: np.random.Generator,
    rate: float,
    sigma: float,
    module_angle: float,
    *,
    original_quirks: bool = False,
) -> Oscillator:
    """Each parameter moves with probability ``rate`` (frequency with ``sigma/10``), then clamps.

    Intended: ``x + N(0, sigma)``. With ``original_quirks`` the original's bug is reproduced:
    ``x += gauss(x, sigma)``, i.e. ``2x + N(0, sigma)`` (docs/encodings.md).
    """
    vals = [o.amplitude, o.phase, o.frequency, o.offset]
    sigmas = (sigma, sigma, sigma * 0.1, sigma)
    for i, s in enumerate(sigmas):
        if rng.random() < rate:
            step = float(rng.normal(0.0, s))
            vals[i] = (2 * vals[i] + step) if original_quirks else (vals[i] + step)
    return clamp_oscillator(Oscillator(*vals), module_angle)


def check_keys(d: Mapping[str, Any], allowed: set[str], where: str) -> None:
    """Reject unknown keys so that a typo in a stored genome is an error, not a silent default."""
    if not isinstance(d, Mapping):
        raise EncodingError(f"{where} must be a mapping, got {type(d).__name__}")
    unknown = set(d) - allowed
    if unknown:
        raise EncodingError(f"{where}: unknown field(s) {sorted(unknown)}")
