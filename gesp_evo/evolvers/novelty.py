"""Novelty search's archive: k-nearest-neighbour sparseness over behaviour descriptors.

This is the novelty NIPES uses (docs/nipes.md, steps 3 and 4), written to reproduce what the
original ARE code computes rather than the textbook definition, because the insertion threshold
(0.9) and the novelty/fitness mix only make sense on that scale:

- the distance is Euclidean between flattened descriptors (for the arena's binary 64-cell grid
  that is the square root of the Hamming distance, so any two distinct grids are >= 1 apart);
- an individual's distances go to every archive member *and* every member of its own
  population, itself included; a population member with an *identical* descriptor (itself
  always) counts as ``identical_distance`` (1.0), not 0. Archive members are measured as they
  are (an identical archived descriptor is at 0);
- novelty is the mean of the ``k`` smallest distances when there are more than ``k + 1`` of
  them, otherwise 0 (too little to compare against);
- then each individual, in population order, enters the archive if its novelty exceeds
  ``novelty_threshold`` or, failing that, a uniform draw is below ``adding_prob``. The draw is
  made only when the threshold test fails (C++'s short-circuit ``||``), so the random stream is
  the original's. The archive is never pruned.

All randomness comes from the Generator passed in; the archive holds no other state than its
descriptors. Individuals without a descriptor (a failed simulation) are skipped everywhere: they
get novelty 0, are nobody's neighbour and never enter the archive.
"""

from __future__ import annotations

import base64
import zlib
from collections.abc import Sequence
from typing import Any

import numpy as np
from scipy.spatial.distance import cdist

Descriptor = np.ndarray | Sequence[float] | None


def effective_k(k: int, popsize: int) -> int:
    """The neighbour count used for a population of ``popsize``: ``k``, or ``popsize // 2`` when
    ``k >= popsize`` (the original's rule for small populations, without its static-variable
    alternation; see ``gesp_evo.evolvers.nipes``)."""
    if k < 1 or popsize < 1:
        raise ValueError(f"k and popsize must be >= 1, got k={k}, popsize={popsize}")
    return max(1, popsize // 2) if k >= popsize else k


def _stack(descriptors: Sequence[Descriptor], dim: int | None) -> tuple[np.ndarray, np.ndarray]:
    """(rows of the present descriptors as float64, their indices in ``descriptors``)."""
    idx = [i for i, d in enumerate(descriptors) if d is not None]
    if not idx:
        return np.zeros((0, dim or 0)), np.zeros(0, dtype=np.int64)
    rows = [np.asarray(descriptors[i], dtype=np.float64).ravel() for i in idx]
    width = rows[0].size if dim is None else dim
    if any(r.size != width for r in rows):
        raise ValueError(f"behaviour descriptors must all have {width} entries")
    return np.vstack(rows), np.asarray(idx, dtype=np.int64)


def knn_sparseness(
    population: Sequence[Descriptor],
    archive: np.ndarray,
    k: int,
    identical_distance: float = 1.0,
) -> np.ndarray:
    """Novelty of each population member (0 for a missing descriptor), as the module explains.

    Args:
        population: one descriptor (or None) per individual of the generation.
        archive: ``(m, d)`` array of archived descriptors (``m`` may be 0).
        k: number of nearest neighbours averaged.
        identical_distance: the distance credited to a population member whose descriptor equals
            this individual's (itself included).
    """
    dim = archive.shape[1] if archive.size else None
    pop, idx = _stack(population, dim)
    out = np.zeros(len(population))
    if len(idx) == 0:
        return out
    within = cdist(pop, pop)
    within[within == 0.0] = identical_distance  # Euclidean 0 exactly when identical
    dist = np.hstack([cdist(pop, archive), within]) if archive.size else within
    if dist.shape[1] <= k + 1:
        return out
    nearest = np.partition(dist, k - 1, axis=1)[:, :k]
    out[idx] = nearest.mean(axis=1)
    return out


class NoveltyArchive:
    """The growing archive of behaviour descriptors and its insertion rule.

    Args:
        rng: Generator for the adding-probability draws (the caller's, never numpy's global).
        k: nearest neighbours averaged (callers may pass a per-generation ``k`` to ``sparseness``).
        novelty_threshold: novelty above which a descriptor always enters the archive.
        adding_prob: probability that any other descriptor enters it.
        identical_distance: see ``knn_sparseness``.
    """

    def __init__(
        self,
        rng: np.random.Generator,
        *,
        k: int = 15,
        novelty_threshold: float = 0.9,
        adding_prob: float = 0.4,
        identical_distance: float = 1.0,
    ) -> None:
        if k < 1:
            raise ValueError(f"k must be >= 1, got {k}")
        if not 0.0 <= adding_prob <= 1.0:
            raise ValueError(f"adding_prob must be in [0, 1], got {adding_prob}")
        self.rng = rng
        self.k = int(k)
        self.novelty_threshold = float(novelty_threshold)
        self.adding_prob = float(adding_prob)
        self.identical_distance = float(identical_distance)
        self._data = np.zeros((0, 0))

    def __len__(self) -> int:
        return int(self._data.shape[0])

    @property
    def descriptors(self) -> np.ndarray:
        """The archived descriptors, one row each, in insertion order (a read-only view)."""
        view = self._data.view()
        view.flags.writeable = False
        return view

    def sparseness(self, population: Sequence[Descriptor], k: int | None = None) -> np.ndarray:
        """Novelty of each individual against the archive and its own population."""
        return knn_sparseness(population, self._data, self.k if k is None else int(k),
                              self.identical_distance)

    def update(self, population: Sequence[Descriptor],
               novelty: Sequence[float] | np.ndarray) -> list[bool]:
        """Apply the insertion rule to each individual in order; returns which were added."""
        if len(novelty) != len(population):
            raise ValueError("update() needs one novelty value per individual")
        added: list[bool] = []
        rows = []
        for d, nov in zip(population, novelty, strict=True):
            take = d is not None and (
                nov > self.novelty_threshold or self.rng.random() < self.adding_prob
            )
            added.append(bool(take))
            if take:
                rows.append(np.asarray(d, dtype=np.float64).ravel())
        if rows:
            new = np.vstack(rows)
            if self._data.size and new.shape[1] != self._data.shape[1]:
                raise ValueError(f"behaviour descriptors must all have {self._data.shape[1]} entries")
            self._data = new if not self._data.size else np.vstack([self._data, new])
        return added

    def state_dict(self) -> dict[str, Any]:
        """JSON-safe state: the descriptors as zlib-compressed float64 bytes in base64 (an arena
        run archives ~10^4 grids of 64 cells, and a checkpoint is written every generation)."""
        data = np.ascontiguousarray(self._data, dtype="<f8")
        return {
            "shape": list(data.shape),
            "data": base64.b64encode(zlib.compress(data.tobytes(), 6)).decode("ascii"),
        }

    def load_state_dict(self, state: dict[str, Any]) -> None:
        raw = zlib.decompress(base64.b64decode(state["data"]))
        self._data = np.frombuffer(raw, dtype="<f8").reshape(state["shape"]).astype(np.float64)
