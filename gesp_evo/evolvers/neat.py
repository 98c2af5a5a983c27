"""NEAT (Stanley & Miikkulainen 2002) as an ask/tell learner over ``NEATGenome`` networks.

The paper learns super mario with NEAT as Verma did with neat-python; this is the project's own
implementation of neat-python's default algorithm (``DefaultGenome``, ``DefaultSpeciesSet``,
``DefaultStagnation``, ``DefaultReproduction``) because neat-python draws from the global
``random`` module and pickles (see ``gesp_evo.encodings.neat``). One generation:

1. every genome of the population is evaluated (``ask`` / ``tell``);
2. species whose best key has not improved for ``max_stagnation`` generations are dropped (the
   ``species_elitism`` best species are always kept);
3. each remaining species gets offspring in proportion to its members' mean adjusted score (at
   least ``min_species_size``), keeps its ``elitism`` best unchanged and breeds the rest from its
   best ``survival_threshold`` share: crossover of two parents (genes of the fitter one, matching
   genes drawn from either) and then mutation (add/delete node, add/delete connection, then
   every weight, bias, activation and enabled flag);
4. the offspring are speciated by compatibility distance against last generation's
   representatives (new species past ``compatibility_threshold``).

Where this departs from neat-python, it says so: scores are *ranks* within the generation (from
the censoring policy, as CMA-ES is told), so a GESP-stopped evaluation's partial value is ranked
by the same rule as in every other learner and the spawn shares do not depend on the
objective's scale; stagnation compares the species' best ``(tier, value)`` key across
generations (neat-python's default ``max``). A split connection's new node starts with bias 0
(the split then leaves the network's function unchanged). All randomness comes from the numpy
``Generator`` given to the learner; the state is plain JSON.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np

from gesp_evo.encodings.neat import (
    MutationSettings,
    NEATGenome,
    NodeIds,
    crossover,
    distance,
    mutate_genome,
)
from gesp_evo.errors import LearnerError
from gesp_evo.evolvers.base import (
    BestSoFar,
    Censoring,
    check_censoring,
    check_tell,
    rank_key,
    ranks,
    record_of,
)
from gesp_evo.stopping import sign


@dataclass
class Species:
    id: int
    representative: NEATGenome
    members: list[int]
    created: int
    last_improved: int
    best: tuple[int, float] | None = None

    def to_json(self) -> dict[str, Any]:
        return {"id": self.id, "representative": self.representative.to_dict(),
                "members": self.members, "created": self.created,
                "last_improved": self.last_improved,
                "best": None if self.best is None else [self.best[0], _enc(self.best[1])]}

    @classmethod
    def from_json(cls, d: Mapping[str, Any]) -> Species:
        best = d["best"]
        return cls(int(d["id"]), NEATGenome.from_dict(d["representative"]),
                   [int(i) for i in d["members"]], int(d["created"]), int(d["last_improved"]),
                   None if best is None else (int(best[0]), float(best[1])))


def _enc(x: float) -> float | str:
    return x if math.isfinite(x) else repr(x)


class NEAT:
    """NEAT learner (module docstring). Defaults are Verma's neat-python config for Mario.

    Args:
        n_inputs, n_outputs: the network interface (from the task's spaces).
        rng: the learner's only source of randomness.
        population: genomes per generation (neat-python's ``pop_size``).
        initial_connection: ``unconnected`` (Verma) or ``full``.
        compatibility_threshold, c_disjoint, c_weight: speciation.
        elitism, survival_threshold, min_species_size: reproduction within a species.
        max_stagnation, species_elitism: stagnation.
        reset_on_extinction: a fresh population when every species went extinct.
        mutation: ``MutationSettings``.
        censoring, direction: ranking of the evaluations (``evolvers.base``).

    Raises:
        LearnerError: invalid parameters (at construction), ``tell`` given other than the
            batch ``ask`` returned, or a state for another learner (``load_state_dict``).
    """

    name = "neat"

    def __init__(
        self,
        n_inputs: int,
        n_outputs: int,
        rng: np.random.Generator,
        *,
        population: int = 150,
        initial_connection: str = "unconnected",
        compatibility_threshold: float = 3.0,
        c_disjoint: float = 2.0,
        c_weight: float = 0.5,
        elitism: int = 2,
        survival_threshold: float = 0.1,
        min_species_size: int = 2,
        max_stagnation: int = 15,
        species_elitism: int = 2,
        reset_on_extinction: bool = True,
        mutation: MutationSettings | None = None,
        censoring: Censoring = "value_at_stop",
        direction: str = "maximize",
    ) -> None:
        if not isinstance(rng, np.random.Generator):
            raise LearnerError("rng must be a numpy.random.Generator (no global random state)")
        if population < 2:
            raise LearnerError(f"neat: population must be >= 2, got {population}")
        if not 0.0 < survival_threshold <= 1.0:
            raise LearnerError(f"neat: survival_threshold must be in (0, 1], got {survival_threshold}")
        self.n_inputs, self.n_outputs = int(n_inputs), int(n_outputs)
        self.rng = rng
        self.pop_size = int(population)
        self.initial_connection = initial_connection
        self.compatibility_threshold = float(compatibility_threshold)
        self.c_disjoint, self.c_weight = float(c_disjoint), float(c_weight)
        self.elitism = int(elitism)
        self.survival_threshold = float(survival_threshold)
        self.min_species_size = max(int(min_species_size), self.elitism, 1)
        self.max_stagnation = int(max_stagnation)
        self.species_elitism = int(species_elitism)
        self.reset_on_extinction = bool(reset_on_extinction)
        self.mutation = mutation or MutationSettings()
        self.censoring = check_censoring(censoring)
        self.sign = sign(direction)
        self.generation = 0
        self.next_node_id = self.n_inputs + self.n_outputs
        self.next_species_id = 1
        self.species: dict[int, Species] = {}
        self.population = self._fresh_population()
        self._best = BestSoFar(self.sign)
        self._speciate()

    # -- the contract ------------------------------------------------------------------------
    @property
    def done(self) -> bool:
        """NEAT never finishes by itself (extinction restarts it); the run's budget ends it."""
        return False

    @property
    def best(self) -> tuple[NEATGenome, float] | None:
        """The best eligible genome told so far and its fitness (None before any): a GESP-stopped
        or failed evaluation never qualifies (Modification 1)."""
        return self._best.best

    def ask(self) -> list[NEATGenome]:
        """The population to evaluate (the same list until ``tell``)."""
        return list(self.population)

    def tell(self, candidates: Sequence[NEATGenome], evaluations: Sequence[Any]) -> None:
        """Score the generation by rank, then breed and speciate the next one."""
        check_tell("neat", self.population, candidates, evaluations)
        for genome, ev in zip(candidates, evaluations, strict=True):
            self._best.consider(genome, ev)
        n = len(candidates)
        scores = [float(n - 1) - r for r in ranks(evaluations, self.censoring, self.sign)]
        keys = [rank_key(record_of(ev), self.censoring, self.sign) for ev in evaluations]
        self.population = self._reproduce(scores, keys)
        self.generation += 1
        self._speciate()

    # -- reproduction ------------------------------------------------------------------------
    def _fresh_population(self) -> list[NEATGenome]:
        s = self.mutation
        return [NEATGenome.initial(self.n_inputs, self.n_outputs, self.rng,
                                   connection=self.initial_connection,
                                   activation=s.activation_default,
                                   weight_stdev=s.weight_init_stdev, bias_stdev=s.bias_init_stdev)
                for _ in range(self.pop_size)]

    def _reproduce(self, scores: list[float], keys: list[tuple[int, float]]) -> list[NEATGenome]:
        gen = self.generation
        # stagnation: a species improves when its best (tier, value) key beats its record
        ranked = []
        for sp in self.species.values():
            best = max(keys[i] for i in sp.members)
            if sp.best is None or best > sp.best:
                sp.best = best
                sp.last_improved = gen
            ranked.append(sp)
        ranked.sort(key=lambda sp: (sp.best, -sp.id), reverse=True)
        alive = [sp for k, sp in enumerate(ranked)
                 if k < self.species_elitism or gen - sp.last_improved < self.max_stagnation]
        for sp in ranked:
            if sp not in alive:
                del self.species[sp.id]
        if not alive:
            if not self.reset_on_extinction:
                raise LearnerError("neat: every species went extinct")
            self.species = {}
            return self._fresh_population()
        lo, hi = min(scores), max(scores)
        spread = max(1.0, hi - lo)
        adjusted = [float(np.mean([scores[i] for i in sp.members]) - lo) / spread for sp in alive]
        spawn = self._spawn_amounts(adjusted, [len(sp.members) for sp in alive])
        ids = NodeIds(self.next_node_id)
        children: list[NEATGenome] = []
        for sp, amount in zip(alive, spawn, strict=True):
            members = sorted(sp.members, key=lambda i: (scores[i], -i), reverse=True)
            elites = members[: min(self.elitism, amount)]
            children.extend(self.population[i] for i in elites)
            amount -= len(elites)
            cutoff = max(int(math.ceil(self.survival_threshold * len(members))), 2)
            parents = members[:cutoff]
            for _ in range(amount):
                a = parents[int(self.rng.integers(len(parents)))]
                b = parents[int(self.rng.integers(len(parents)))]
                if (scores[b], -b) > (scores[a], -a):
                    a, b = b, a
                child = crossover(self.population[a], self.population[b], self.rng)
                children.append(mutate_genome(child, self.rng, self.mutation, ids))
        self.next_node_id = ids.next_id
        return children

    def _spawn_amounts(self, adjusted: list[float], sizes: list[int]) -> list[int]:
        """neat-python's ``DefaultReproduction.compute_spawn``: move each species halfway to its
        share of the population, then normalise to ``pop_size``."""
        total = sum(adjusted)
        amounts = []
        for af, ps in zip(adjusted, sizes, strict=True):
            s = max(self.min_species_size, af / total * self.pop_size) if total > 0 else \
                self.min_species_size
            d = (s - ps) * 0.5
            c = int(round(d))
            spawn = ps
            if abs(c) > 0:
                spawn += c
            elif d > 0:
                spawn += 1
            elif d < 0:
                spawn -= 1
            amounts.append(spawn)
        norm = self.pop_size / sum(amounts)
        return [max(self.min_species_size, int(round(n * norm))) for n in amounts]

    # -- speciation --------------------------------------------------------------------------
    def _speciate(self) -> None:
        """neat-python's ``DefaultSpeciesSet.speciate``, in a fixed order (no set iteration)."""
        pop = self.population
        unassigned = list(range(len(pop)))
        reps: dict[int, int] = {}
        members: dict[int, list[int]] = {}
        for sid, sp in sorted(self.species.items()):
            if not unassigned:
                break
            d, idx = min((distance(sp.representative, pop[i], self.c_disjoint, self.c_weight), i)
                         for i in unassigned)
            reps[sid] = idx
            members[sid] = [idx]
            unassigned.remove(idx)
        for i in unassigned:
            best: tuple[float, int] | None = None
            for sid, r in reps.items():
                d = distance(pop[r], pop[i], self.c_disjoint, self.c_weight)
                if d < self.compatibility_threshold and (best is None or d < best[0]):
                    best = (d, sid)
            if best is None:
                sid = self.next_species_id
                self.next_species_id += 1
                reps[sid] = i
                members[sid] = [i]
            else:
                members[best[1]].append(i)
        new: dict[int, Species] = {}
        for sid, idx in reps.items():
            old = self.species.get(sid)
            if old is None:
                new[sid] = Species(sid, pop[idx], sorted(members[sid]), self.generation,
                                   self.generation)
            else:
                new[sid] = Species(sid, pop[idx], sorted(members[sid]), old.created,
                                   old.last_improved, old.best)
        self.species = new

    # -- checkpoints -------------------------------------------------------------------------
    def state_dict(self) -> dict[str, Any]:
        """JSON-safe state; with ``load_state_dict`` the run continues identically."""
        best = self._best.best
        return {
            "learner": self.name, "rng": self.rng.bit_generator.state,
            "generation": self.generation, "next_node_id": self.next_node_id,
            "next_species_id": self.next_species_id,
            "population": [g.to_dict() for g in self.population],
            "species": [sp.to_json() for sp in self.species.values()],
            "mutation": {**asdict(self.mutation),
                         "activation_options": list(self.mutation.activation_options)},
            "best": None if best is None else {"genome": best[0].to_dict(),
                                                "fitness": _enc(best[1])},
        }

    def load_state_dict(self, state: Mapping[str, Any]) -> None:
        if state.get("learner") != self.name:
            raise LearnerError(f"state is for {state.get('learner')!r}, not {self.name!r}")
        self.rng.bit_generator.state = state["rng"]
        self.generation = int(state["generation"])
        self.next_node_id = int(state["next_node_id"])
        self.next_species_id = int(state["next_species_id"])
        self.population = [NEATGenome.from_dict(g) for g in state["population"]]
        best = state.get("best")
        self._best = BestSoFar(self.sign)
        if best is not None:
            self._best.restore(NEATGenome.from_dict(best["genome"]), float(best["fitness"]))
        self.species = {}
        for d in state["species"]:
            sp = Species.from_json(d)
            self.species[sp.id] = sp
        self.mutation = MutationSettings(**state["mutation"])
