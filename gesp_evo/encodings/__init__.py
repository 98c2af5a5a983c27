"""Body encodings: for the 2D modular creatures L-System (the paper's), direct and CPPN; for
the exploration arenas the wheeled robot (``wheeled``).

Every genome follows the contract in ``gesp_evo.encodings.base.Genome``. ``genome_from_dict``
rebuilds any stored genome from its ``kind``, which is how learners restore checkpoints without
knowing which encoding they evolve.
"""

from collections.abc import Mapping
from typing import Any

from gesp_evo.encodings.base import Genome
from gesp_evo.encodings.cppn import CPPNGenome
from gesp_evo.encodings.direct import DirectGenome
from gesp_evo.encodings.lsystem import LSystemGenome
from gesp_evo.encodings.neat import NEATGenome
from gesp_evo.encodings.reference import reference_initial_population
from gesp_evo.encodings.vector import VectorGenome
from gesp_evo.encodings.wheeled import WheeledGenome
from gesp_evo.errors import EncodingError

#: Genome classes by their ``kind``: the one registry. ``genome_from_dict`` rebuilds any of them,
#: and a config's ``task.genome.type`` accepts every entry that can ``decode`` a body, so
#: registering a class here is all a new encoding needs.
GENOMES: dict[str, type[Genome]] = {
    LSystemGenome.kind: LSystemGenome,
    DirectGenome.kind: DirectGenome,
    CPPNGenome.kind: CPPNGenome,
    VectorGenome.kind: VectorGenome,
    WheeledGenome.kind: WheeledGenome,
    NEATGenome.kind: NEATGenome,
}


def body_encodings() -> list[str]:
    """The registered kinds that decode a body: every genome with ``decode`` that does not say
    ``decodes_body = False`` (controller genomes: plain vectors, NEAT networks)."""
    return sorted(k for k, cls in GENOMES.items()
                  if callable(getattr(cls, "decode", None)) and getattr(cls, "decodes_body", True))


def genome_from_dict(d: Mapping[str, Any]) -> Any:
    """Rebuild a genome of any registered encoding from ``to_dict`` output."""
    if not isinstance(d, Mapping) or "kind" not in d:
        raise EncodingError("a stored genome must be a mapping with a 'kind'")
    cls = GENOMES.get(d["kind"])
    if cls is None:
        raise EncodingError(f"unknown genome kind {d['kind']!r}; known: {sorted(GENOMES)}")
    return cls.from_dict(d)


__all__ = [
    "GENOMES",
    "CPPNGenome",
    "DirectGenome",
    "EncodingError",
    "Genome",
    "LSystemGenome",
    "VectorGenome",
    "WheeledGenome",
    "body_encodings",
    "NEATGenome",
    "genome_from_dict",
    "reference_initial_population",
]
