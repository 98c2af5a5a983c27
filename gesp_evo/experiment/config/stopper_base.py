"""What every stopper config shares: its leaves and the constructor arguments it gives.

A registered stopper's model derives from :class:`StopperModel` (a derived model too), so the
platform reads any of them the same way: :meth:`StopperModel.leaves` as ``Stopper.leaves`` gives
a stopper's, :meth:`StopperModel.arguments` as the keywords its class is constructed with.
"""

from __future__ import annotations

from collections.abc import Iterator
from typing import TYPE_CHECKING, Any

from gesp_evo.experiment.config.strict import Strict


class StopperModel(Strict):
    """A stopper config: ``type`` and the parameters of the stopper's constructor."""

    if TYPE_CHECKING:  # every subclass's ``Literal`` tag
        type: str

    def leaves(self) -> Iterator[StopperModel]:
        """The leaf configs in the order ``any_of`` asks them (itself, for a leaf)."""
        yield self

    def arguments(self) -> dict[str, Any]:
        """The constructor's keyword arguments (every field but ``type`` and ``risk``, the
        platform's risk budget); the platform adds ``direction`` and ``t_max`` where the
        constructor takes them."""
        return {name: getattr(self, name) for name in type(self).model_fields
                if name not in ("type", "risk")}
