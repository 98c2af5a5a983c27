"""pycma's state in a checkpoint, loaded without letting the checkpoint run code.

pycma's ``CMAEvolutionStrategy`` has no public state export, so a checkpoint keeps it pickled
(base64). A pickle names the callables that rebuild it, and ``pickle.loads`` imports and calls
whatever it names: a run directory someone sent you could then run any code on ``gesp-evo
resume``. ``load_es`` unpickles with an allow-list instead: exactly the classes and helper
functions a pycma strategy made by this project holds (pycma's own classes, numpy arrays and
Generators, our ``GeneratorRandn``). Anything else is refused with a ``StoreError`` before a
single object is built, so nothing runs. A pycma or numpy upgrade that pickles a new class
shows up as that same clear error (and in ``tests/test_resilience.py``), never as code
that runs silently.
"""

from __future__ import annotations

import base64
import binascii
import io
import pickle
from typing import Any

from gesp_evo.errors import StoreError

#: (module, name) pairs a checkpointed pycma strategy may name; nothing else is ever imported.
ALLOWED: frozenset[tuple[str, str]] = frozenset({
    ("builtins", "range"),  # pycma's selective-mirror indices (popsize 4: range(0, 0))
    ("cma.boundary_handler", "BoundNone"),
    ("cma.boundary_handler", "BoundTransform"),
    ("cma.evolution_strategy", "CMAEvolutionStrategy"),
    ("cma.evolution_strategy", "_CMASolutionDict_functional"),
    ("cma.evolution_strategy", "_CMAStopDict"),
    ("cma.evolution_strategy", "_StopTolXStagnation"),
    ("cma.evolution_strategy", "_cc_from_c1"),
    ("cma.evolution_strategy", "_pass"),
    ("cma.logger", "CMADataLogger"),
    ("cma.optimization_tools", "BestSolution"),
    ("cma.options_parameters", "CMAOptions"),
    ("cma.options_parameters", "CMAParameters"),
    ("cma.options_parameters", "is_feasible"),
    ("cma.recombination_weights", "RecombinationWeights"),
    ("cma.sampler", "GaussFullSampler"),
    ("cma.sigma_adaptation", "CMAAdaptSigmaCSA"),
    ("cma.transformations", "DiagonalDecoding"),
    ("cma.transformations", "GenoPheno"),
    ("cma.transformations", "RoundIntegerVariables"),
    ("cma.utilities.utils", "BlancClass"),
    ("cma.utilities.utils", "DictFromTagsInString"),
    ("cma.utilities.utils", "ElapsedWCTime"),
    ("cma.utilities.utils", "MoreToWrite"),
    ("cma.utilities.utils", "SolutionDict"),
    ("gesp_evo.evolvers.cmaes", "GeneratorRandn"),
    ("numpy", "dtype"),
    ("numpy", "ndarray"),
    ("numpy._core.multiarray", "_reconstruct"),
    ("numpy._core.multiarray", "scalar"),
    ("numpy.core.multiarray", "_reconstruct"),  # numpy 1.x names
    ("numpy.core.multiarray", "scalar"),
    ("numpy.linalg", "eigh"),
    ("numpy.random._pcg64", "PCG64"),
    ("numpy.random._pickle", "__bit_generator_ctor"),
    ("numpy.random._pickle", "__generator_ctor"),
    ("numpy.random.bit_generator", "SeedSequence"),
    ("numpy.random.bit_generator", "__pyx_unpickle_SeedSequence"),
})


class _AllowListUnpickler(pickle.Unpickler):
    def find_class(self, module: str, name: str) -> Any:
        if (module, name) not in ALLOWED:
            raise StoreError(
                f"checkpoint: the learner state names {module}.{name}, which no gesp-evo "
                "checkpoint holds; refusing to load it (the run store may have been tampered "
                "with, or written by another pycma version)")
        return super().find_class(module, name)


def dump_es(es: Any) -> str:
    """A pycma strategy as base64 text for a JSON checkpoint."""
    return base64.b64encode(pickle.dumps(es)).decode("ascii")


def load_es(text: str) -> Any:
    """The pycma strategy ``dump_es`` wrote; refuses (``StoreError``) any pickle naming a
    callable outside ``ALLOWED``."""
    try:
        raw = base64.b64decode(text, validate=True)
    except (binascii.Error, TypeError, ValueError):
        raise StoreError("checkpoint: the learner state is not base64 text") from None
    try:
        return _AllowListUnpickler(io.BytesIO(raw)).load()
    except StoreError:
        raise
    except Exception as exc:  # truncated or garbled bytes
        raise StoreError(f"checkpoint: the learner state cannot be read ({type(exc).__name__}: "
                         f"{exc})") from None
