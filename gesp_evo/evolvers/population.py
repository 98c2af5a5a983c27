"""What the population learners share: the members kept between generations with their records.

``GenerationalEA`` and ``MuPlusLambda`` differ only in how they pick parents (tournaments, or
uniform draws from the survivors) and what they keep (the offspring, or the best of parents and
offspring). The bookkeeping around that is here, once: the members and their evaluation
records, offspring as one mutation of each picked parent (the lineage a nested run reads), and
the checkpoint, which stores the members under the learner's own key (``members_key``) and
its integer sizes (``size_fields``) beside the base learner's state.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any, ClassVar

from gesp_evo.encodings import genome_from_dict
from gesp_evo.evolvers.base import Learner, Record, decode_record, encode_record


class PopulationLearner(Learner):
    """A learner that keeps ``members`` (genomes) and their ``records`` between generations.

    Subclasses say which sizes they checkpoint (``size_fields``: attribute names, which are
    also the state's keys) and under which key the members are stored (``members_key``), and
    implement ``_initial_batch``, ``_next_batch`` (usually through :meth:`_offspring`) and
    ``_absorb``.
    """

    members_key: ClassVar[str] = "population"
    size_fields: ClassVar[tuple[str, ...]] = ()

    def __init__(self, *args: Any, **kwargs: Any) -> None:
        """As :class:`Learner` (the subclasses name every parameter)."""
        super().__init__(*args, **kwargs)
        self.members: list[Any] = []
        self.records: list[Record] = []

    def _offspring(self, parents: list[Any]) -> list[Any]:
        """One mutation of each parent, in order; the parents become the batch's lineage."""
        self._lineage = parents
        return [parent.mutate(self.rng) for parent in parents]

    def state_dict(self) -> dict[str, Any]:
        state = super().state_dict()
        state.update({name: getattr(self, name) for name in self.size_fields})
        state[self.members_key] = [g.to_dict() for g in self.members]
        state["records"] = [encode_record(r) for r in self.records]
        return state

    def load_state_dict(self, state: Mapping[str, Any]) -> None:
        super().load_state_dict(state)
        for name in self.size_fields:
            setattr(self, name, int(state[name]))
        self.members = [genome_from_dict(g) for g in state[self.members_key]]
        self.records = [decode_record(r) for r in state["records"]]
