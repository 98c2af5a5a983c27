"""NIPES: novelty-driven, increasing-population (IPOP) CMA-ES, the arena's learner.

NIPES (Le Goff et al. 2020) is CMA-ES whose candidates are ranked by a mix of their fitness and
their novelty, restarted with a doubled population whenever the search stagnates. This module
follows what the GESP experiment ran (docs/nipes.md), on pycma
(CMA-ES itself is not re-implemented here). One generation:

1. ``ask``: lambda samples ``m + sigma N(0, C)``, used unclipped as controller weights.
2. The platform evaluates them (under GESP, some are cut short; their partial fitness and
   partial behaviour descriptor are used, as the original did).
3. Novelty of each candidate against the archive and the generation (``evolvers.novelty``), with
   ``k_eff = k``, or ``lambda // 2`` when ``k >= lambda``; then the archive insertion rule.
4. Ranking value (docs/nipes.md, step 5). The original minimises
   ``v = (1 - r) (1 - f) + r (1 - novelty)``; here the score
   ``s = (1 - r) * sign * f + r * novelty`` is maximised and pycma (a minimiser) is told
   ``v = 1 - s``, which for the arena (maximised f) is exactly the original's value. ``r`` is the
   novelty weight: ``novelty_ratio`` (1.0) in the first generation after each (re)start, then
   ``r -= novelty_decrement`` after every generation while ``r > 0`` (clamped at 0), so a
   20-generation phase runs ``r = 1.0, 0.95, ..., 0.05``.
   Censoring (``evolvers.base``): ``value_at_stop`` uses the stopped evaluation's partial f as
   is; ``rank_below_completed`` shifts the values of stopped evaluations so each is worse than
   every evaluation of the generation that was not stopped (order among them kept). A failed
   evaluation is told a value worse than all others.
5. ``tell``; then the generation's best raw fitness (the best under the censoring policy, not
   the novelty-mixed value) is appended to the stagnation history.
6. Restart (IPOP) if any of:
   (a) descriptor stagnation: the per-coordinate sample standard deviation of the generation's
       behaviour descriptors is <= ``population_stagnation_threshold`` in every coordinate;
   (b) fitness stagnation: the history holds >= ``stagnation_length`` entries and the sample
       standard deviation (ddof 1) of its last ``stagnation_length`` entries is <=
       ``FITNESS_STAGNATION_STD`` = 0.05 (hard-coded in the original, not a parameter);
   (c) pycma's own termination criteria on the search distribution (``es.stop()``: tolx,
       tolfacupx, tolupsigma, noeffectaxis, noeffectcoord, tolconditioncov, tolxstagnation).
       Its criteria on the told values (tolfun, tolfunhist, tolfunrel, tolflatfitness,
       tolstagnation) are switched off: (b) is the fitness-based test, and the told value is
       not a fixed objective (it drifts with r and the archive) and ties by construction when
       novelty carries no information (r = 1 with no descriptors, or too few neighbours), which
       pycma would read as a flat landscape and stop every generation.
   A restart multiplies lambda by ``incr_pop``, builds a fresh pycma instance (C = I,
   sigma = sigma0, paths 0), empties the history and resets ``r``. The new mean: with
   ``elitist_restart`` the best eligible candidate so far; otherwise the first restart reuses the
   original ``x0`` and later ones draw ``U[-1, 1]^n`` (what the original code does).
   The novelty archive and the best-so-far survive restarts.

pycma settings: ``popsize`` lambda, ``CMA_active`` off (libcmaes ran rank-1 + rank-mu only),
recombination weights ``ln(mu + 1) - ln(i)`` for ``i <= mu = lambda // 2`` (libcmaes'; pycma's
default is ``ln((lambda + 1) / 2) - ln(i)``), no bounds, ``randn`` from the learner's Generator,
``seed`` NaN so numpy's global RNG is never seeded or drawn from.

Deviations from the original (each deliberate):

- (a) uses the behaviour descriptor (the arena's 64-cell visited grid), not the final (x, y, z)
  position, because the platform's evaluation record carries the descriptor and no position. On
  binary grids the test fires exactly when every candidate visited the same cells (the original
  fired when nothing moved), so it fires somewhat more often than the original's.
- ``k`` is decided per generation from lambda. The original keeps it in a static variable that
  the rule overwrites, so with lambda = 10 it alternates 5, 15, 5, ... (with 15 and
  lambda = 10 early generations get novelty 0 for everyone). Here lambda = 10 always uses 5.
- Later non-elitist restarts draw their mean from the learner's Generator, not from an unseeded
  ``std::rand``, so runs are reproducible.
- (c) fires on pycma's distribution criteria; libcmaes' were all disabled in the original. In a
  171-dim search with 20-generation phases they essentially never fire before (b) does.
- Learning rates are pycma's for the given weights (the same formulas as libcmaes' up to minor
  details such as pycma's ``cmu`` and ``damps``).
- ``r`` is clamped at 0; the original's float loop stops at about -3e-16.
- The novelty-mixed value uses ``sign * f`` so that minimised objectives work too; for the arena
  (maximised, f in [0, 1]) it is the original formula.
- Evaluations without a descriptor (failed simulations) get novelty 0, never enter the archive
  and are ignored by (a); a generation in which every evaluation failed adds nothing to the
  history of (b).
- Termination: never by itself (``done`` is False); the run's budget of simulated steps ends it
  (the original stopped on 10 000 + lambda evaluations or 12 h wall clock).
- pycma is told the values ``v`` themselves, not their ranks as in ``evolvers.cmaes``; its
  update only uses their order either way, and ``es.fit`` then records the original's quantity.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Sequence
from typing import Any

import cma
import numpy as np

from gesp_evo.errors import LearnerError
from gesp_evo.evolvers.base import (
    BestSoFar,
    Censoring,
    VectorBest,
    check_censoring,
    check_tell,
    rank_key,
    record_of,
    same_vector,
)
from gesp_evo.evolvers.checkpoint import dump_es, load_es
from gesp_evo.evolvers.cmaes import GeneratorRandn, pycma_options
from gesp_evo.evolvers.novelty import NoveltyArchive, effective_k
from gesp_evo.stopping.base import FAILED, sign

log = logging.getLogger(__name__)

#: Fitness-stagnation threshold on the standard deviation of the last ``stagnation_length``
#: generation bests (hard-coded in the original's IPOP stop test; docs/nipes.md, step 7).
FITNESS_STAGNATION_STD = 0.05


def libcmaes_weights(popsize: int) -> list[float]:
    """libcmaes' recombination weights ``ln(mu + 1) - ln(i)``, ``i = 1..mu``, then zeros for the
    unselected ``popsize - mu`` (pycma normalises the positive part to sum 1)."""
    mu = popsize // 2
    return [math.log(mu + 1) - math.log(i) for i in range(1, mu + 1)] + [0.0] * (popsize - mu)


class NIPES(VectorBest):
    """NIPES learner over flat parameter vectors (the module docstring explains the algorithm).

    Args:
        n_params: dimension of the search space (171 for the arena's Elman controller).
        rng: the learner's own Generator: CMA-ES samples, initial and restart means, the archive's
            adding draws all come from it.
        sigma0: initial step size of every (re)start.
        popsize: initial lambda.
        x0: initial mean; None draws ``U[-1, 1]^n`` from ``rng``.
        novelty_ratio: novelty weight ``r`` at the start of every phase.
        novelty_decrement: decrease of ``r`` per generation.
        k: nearest neighbours for novelty (``lambda // 2`` when ``k >= lambda``).
        novelty_threshold: novelty above which a descriptor always enters the archive.
        archive_adding_prob: probability that any other descriptor enters it.
        stagnation_length: window (generations) of the fitness-stagnation test.
        population_stagnation_threshold: descriptor standard deviation under which a generation
            counts as stagnant.
        incr_pop: lambda multiplier at each restart.
        elitist_restart: restart from the best eligible candidate instead of the original rule.
        censoring: ``value_at_stop`` or ``rank_below_completed`` (``evolvers.base``).
        direction: ``maximize`` or ``minimize``.

    Raises:
        LearnerError: invalid parameters (at construction), ``tell`` given other than the
            batch ``ask`` returned, or a state for another learner (``load_state_dict``).
    """

    name = "nipes"

    def __init__(
        self,
        n_params: int,
        rng: np.random.Generator,
        *,
        sigma0: float = 1.0,
        popsize: int = 10,
        x0: Sequence[float] | None = None,
        novelty_ratio: float = 1.0,
        novelty_decrement: float = 0.05,
        k: int = 15,
        novelty_threshold: float = 0.9,
        archive_adding_prob: float = 0.4,
        stagnation_length: int = 20,
        population_stagnation_threshold: float = 1e-5,
        incr_pop: int = 2,
        elitist_restart: bool = False,
        censoring: Censoring = "value_at_stop",
        direction: str = "maximize",
    ) -> None:
        if not isinstance(rng, np.random.Generator):
            raise LearnerError("rng must be a numpy.random.Generator (no global random state)")
        if n_params < 1:
            raise LearnerError(f"n_params must be >= 1, got {n_params}")
        if not sigma0 > 0:
            raise LearnerError(f"sigma0 must be > 0, got {sigma0}")
        if popsize < 2:
            raise LearnerError(f"popsize must be >= 2, got {popsize}")
        if not 0.0 <= novelty_ratio <= 1.0 or novelty_decrement < 0:
            raise LearnerError("novelty_ratio must be in [0, 1] and novelty_decrement >= 0")
        if stagnation_length < 2:
            raise LearnerError(f"stagnation_length must be >= 2, got {stagnation_length}")
        if incr_pop < 1:
            raise LearnerError(f"incr_pop must be >= 1, got {incr_pop}")
        if direction not in ("maximize", "minimize"):
            raise LearnerError(f"direction must be 'maximize' or 'minimize', got {direction!r}")
        self.n_params = int(n_params)
        self.rng = rng
        self.sigma0 = float(sigma0)
        self.novelty_ratio = float(novelty_ratio)
        self.novelty_decrement = float(novelty_decrement)
        self.k = int(k)
        self.stagnation_length = int(stagnation_length)
        self.population_stagnation_threshold = float(population_stagnation_threshold)
        self.incr_pop = int(incr_pop)
        self.elitist_restart = bool(elitist_restart)
        self.censoring = check_censoring(censoring)
        self.direction = direction
        self.sign = sign(direction)
        self.x0 = np.array(self.rng.uniform(-1.0, 1.0, self.n_params) if x0 is None else x0,
                           dtype=float)
        if self.x0.shape != (self.n_params,):
            raise LearnerError(f"x0 must have {self.n_params} entries, got shape {self.x0.shape}")
        self.archive = NoveltyArchive(self.rng, k=self.k, novelty_threshold=novelty_threshold,
                                      adding_prob=archive_adding_prob)
        #: current lambda, doubled (times ``incr_pop``) at each restart
        self.popsize = int(popsize)
        #: novelty weight r of the next generation
        self.novelty_weight = self.novelty_ratio
        #: best raw fitness (``sign * f``) of each generation of the current phase
        self.history: list[float] = []
        self.generation = 0
        self.phase_generation = 0
        self.restarts = 0
        #: why each restart happened: (generation, reason)
        self.restart_log: list[tuple[int, str]] = []
        self._best = BestSoFar(self.sign, keep=lambda x: np.array(x, dtype=float))
        self._pending: list[np.ndarray] | None = None
        self._es = self._new_es(self.x0)

    # -- pycma -------------------------------------------------------------------------------
    def _new_es(self, mean: np.ndarray) -> cma.CMAEvolutionStrategy:
        opts: dict[str, Any] = {
            "popsize": self.popsize,
            "CMA_active": False,
            "CMA_recombination_weights": libcmaes_weights(self.popsize),
            "bounds": [None, None],
            # fitness-value stops stay off (pycma_options): (b) is NIPES' own; the told value
            # drifts with r and the archive, and ties by construction (r = 1, no novelty)
            **pycma_options(self.rng),
        }
        return cma.CMAEvolutionStrategy(list(map(float, mean)), self.sigma0, opts)

    # -- the learner contract ----------------------------------------------------------------
    @property
    def done(self) -> bool:
        """NIPES never finishes by itself: it restarts; the run's budget ends it."""
        return False

    def ask(self) -> list[np.ndarray]:
        """The next generation (lambda vectors). Idempotent until ``tell``."""
        if self._pending is None:
            self._pending = [np.asarray(x, dtype=float) for x in self._es.ask()]
        return [x.copy() for x in self._pending]

    def tell(self, candidates: Sequence[np.ndarray], evaluations: Sequence[Any]) -> None:
        """Novelty, ranking value, CMA-ES update, stagnation tests and a restart if due."""
        pending = self._pending
        check_tell("nipes", pending, candidates, evaluations, same_vector)
        assert pending is not None  # check_tell raised otherwise
        records = [record_of(ev) for ev in evaluations]
        for x, ev in zip(pending, evaluations, strict=True):
            self._best.consider(x, ev)
        descriptors = [self._descriptor(ev, rec) for ev, rec in zip(evaluations, records, strict=True)]
        novelty = self.archive.sparseness(descriptors, effective_k(self.k, len(pending)))
        self.archive.update(descriptors, novelty)
        values = self.cma_values(records, novelty, self.novelty_weight)
        self._es.tell(pending, values)
        self._pending = None
        keys = [rank_key(rec, self.censoring, self.sign) for rec in records]
        top = max(keys)
        if top[0] > 0:  # at least one evaluation did not fail
            self.history.append(float(top[1]))
        self.generation += 1
        self.phase_generation += 1
        if self.novelty_weight > 0:
            self.novelty_weight = max(0.0, self.novelty_weight - self.novelty_decrement)
        reason = self._stagnation(descriptors)
        if reason is not None:
            self._restart(reason)

    # -- pieces --------------------------------------------------------------------------------
    @staticmethod
    def _descriptor(ev: Any, rec: dict[str, Any]) -> np.ndarray | None:
        d = getattr(ev, "descriptor", None)
        if d is None or rec["outcome"] == FAILED:
            return None
        arr = np.asarray(d, dtype=float).ravel()
        return arr if arr.size and np.isfinite(arr).all() else None

    def cma_values(self, records: Sequence[dict[str, Any]], novelty: Sequence[float] | np.ndarray,
                   r: float) -> list[float]:
        """The values told to pycma (minimised): ``1 - [(1 - r) sign f + r novelty]``, with the
        censoring policy's tiers kept apart (stopped below completed under
        ``rank_below_completed``; failed below everything)."""
        tiers: list[int] = []
        values: list[float] = []
        for rec, nov in zip(records, novelty, strict=True):
            tier, signed_f = rank_key(rec, self.censoring, self.sign)
            tiers.append(tier)
            values.append(1.0 - ((1.0 - r) * signed_f + r * float(nov)) if tier > 0 else math.nan)
        # shift each lower tier above (worse than) the worst value of the tiers over it
        ceiling = -math.inf
        for tier in (2, 1):
            members = [i for i, t in enumerate(tiers) if t == tier]
            if not members:
                continue
            low = min(values[i] for i in members)
            shift = ceiling - low + 1.0 if math.isfinite(ceiling) and low <= ceiling else 0.0
            for i in members:
                values[i] += shift
            ceiling = max(values[i] for i in members)
        worst = ceiling + 1.0 if math.isfinite(ceiling) else 0.0
        return [worst if t == 0 else v for t, v in zip(tiers, values, strict=True)]

    def _stagnation(self, descriptors: Sequence[np.ndarray | None]) -> str | None:
        """Why the current phase should end (None: it goes on)."""
        present = [d for d in descriptors if d is not None]
        if len(present) >= 2 and len({d.size for d in present}) == 1:
            spread = np.std(np.vstack(present), axis=0, ddof=1)
            if bool(np.all(spread <= self.population_stagnation_threshold)):
                return "descriptor stagnation"
        window = self.history[-self.stagnation_length:]
        if len(window) >= self.stagnation_length and np.std(window, ddof=1) <= FITNESS_STAGNATION_STD:
            return "fitness stagnation"
        stop = self._es.stop()
        if stop:
            return "pycma: " + ", ".join(sorted(stop))
        return None

    def _restart(self, reason: str) -> None:
        self.restarts += 1
        self.restart_log.append((self.generation, reason))
        if self.elitist_restart and self.best_candidate is not None:
            mean = self.best_candidate
        elif self.restarts == 1:
            mean = self.x0
        else:
            mean = self.rng.uniform(-1.0, 1.0, self.n_params)
        self.popsize *= self.incr_pop
        self.history = []
        self.novelty_weight = self.novelty_ratio
        self.phase_generation = 0
        log.info("NIPES restart %d after generation %d (%s): lambda = %d",
                 self.restarts, self.generation, reason, self.popsize)
        self._es = self._new_es(mean)

    # -- checkpoints -------------------------------------------------------------------------
    def state_dict(self) -> dict[str, Any]:
        """Everything needed to continue identically, JSON-safe (pycma pickled, base64,
        loaded back through an allow-list: ``gesp_evo.evolvers.checkpoint``)."""
        return {
            "learner": self.name,
            "es": dump_es(self._es),
            "rng": self.rng.bit_generator.state,
            "x0": self.x0.tolist(),
            "popsize": self.popsize,
            "novelty_weight": self.novelty_weight,
            "history": list(self.history),
            "generation": self.generation,
            "phase_generation": self.phase_generation,
            "restarts": self.restarts,
            "restart_log": [list(e) for e in self.restart_log],
            "archive": self.archive.state_dict(),
            "pending": None if self._pending is None else [x.tolist() for x in self._pending],
            "best_candidate": None if self.best_candidate is None else self.best_candidate.tolist(),
            "best_fitness": self.best_fitness,
        }

    def load_state_dict(self, state: dict[str, Any]) -> None:
        if state.get("learner", self.name) != self.name:
            raise LearnerError(f"state is for {state.get('learner')!r}, not {self.name!r}")
        self._es = load_es(state["es"])
        randn = self._es.opts["randn"]
        if isinstance(randn, GeneratorRandn):  # one Generator for pycma, archive and restarts
            self.rng = randn.rng
        self.rng.bit_generator.state = state["rng"]
        self.archive.rng = self.rng
        self.archive.load_state_dict(state["archive"])
        self.x0 = np.asarray(state["x0"], dtype=float)
        self.popsize = int(state["popsize"])
        self.novelty_weight = float(state["novelty_weight"])
        self.history = [float(v) for v in state["history"]]
        self.generation = int(state["generation"])
        self.phase_generation = int(state["phase_generation"])
        self.restarts = int(state["restarts"])
        self.restart_log = [(int(g), str(r)) for g, r in state["restart_log"]]
        pending = state.get("pending")
        self._pending = None if pending is None else [np.asarray(x, dtype=float) for x in pending]
        bc = state.get("best_candidate")
        self._best.restore(None if bc is None else np.asarray(bc, dtype=float),
                           state.get("best_fitness"))
