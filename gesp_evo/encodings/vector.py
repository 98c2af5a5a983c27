"""``VectorGenome``: a flat parameter vector as a genome, for the genome learners.

The (mu + lambda) and generational learners evolve genomes (``mutate``/``to_dict``); this makes a
controller vector one of them, so the same learners can search a body's controller in the nested
loop. Values live in the normalised box ``[-1, 1]^n`` (what a controller space maps to its
bounds, see ``gesp_evo.controllers.modular2d``); mutation adds Gaussian noise of ``sigma`` to
every coordinate and clips back into the box.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any, ClassVar

import numpy as np

from gesp_evo.errors import EncodingError


@dataclass(frozen=True)
class VectorGenome:
    """An immutable vector in ``[-1, 1]^n`` with its mutation step."""

    kind: ClassVar[str] = "vector"
    decodes_body: ClassVar[bool] = False
    values: tuple[float, ...]
    sigma: float = 0.1

    def __post_init__(self) -> None:
        if len(self.values) < 1:
            raise EncodingError("vector genome: values must not be empty")
        if not self.sigma > 0:
            raise EncodingError(f"vector genome: sigma must be > 0, got {self.sigma!r}")

    @classmethod
    def random(cls, rng: np.random.Generator, *, size: int, sigma: float = 0.1) -> VectorGenome:
        """Uniform in the box."""
        if size < 1:
            raise EncodingError(f"vector genome: size must be >= 1, got {size}")
        return cls(tuple(float(v) for v in rng.uniform(-1.0, 1.0, size=size)), float(sigma))

    @classmethod
    def of(cls, values: Any, sigma: float = 0.1) -> VectorGenome:
        """A genome holding ``values`` (clipped into the box)."""
        arr = np.clip(np.asarray(values, dtype=float).ravel(), -1.0, 1.0)
        return cls(tuple(float(v) for v in arr), float(sigma))

    def mutate(self, rng: np.random.Generator) -> VectorGenome:
        noise = rng.normal(0.0, self.sigma, size=len(self.values))
        return VectorGenome.of(np.asarray(self.values) + noise, self.sigma)

    def vector(self) -> np.ndarray:
        return np.asarray(self.values, dtype=float)

    def to_dict(self) -> dict[str, Any]:
        return {"kind": self.kind, "values": list(self.values), "sigma": self.sigma}

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> VectorGenome:
        if d.get("kind") != cls.kind:
            raise EncodingError(f"not a vector genome: kind={d.get('kind')!r}")
        values = d.get("values")
        if not isinstance(values, list) or not all(
            isinstance(v, int | float) and not isinstance(v, bool) for v in values
        ):
            raise EncodingError("vector genome: 'values' must be a list of numbers")
        return cls(tuple(float(v) for v in values), float(d.get("sigma", 0.1)))


def as_vector(candidate: Any) -> np.ndarray:
    """A learner's candidate as a float vector (numpy arrays pass through)."""
    if isinstance(candidate, VectorGenome):
        return candidate.vector()
    return np.asarray(candidate, dtype=float)
