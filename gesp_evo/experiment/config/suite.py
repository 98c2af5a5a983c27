"""The suite model: a grid of experiments, every combination of one variant per axis, per seed."""

from __future__ import annotations

from typing import Annotated, Any

from pydantic import Field

from gesp_evo.experiment.config.strict import Strict


class SuiteConfig(Strict):
    """A grid of experiments: every combination of one variant per axis, for every seed."""

    name: str = "suite"
    """The suite's name (its default directory is runs/<name>)."""
    base: str
    """The base experiment file, relative to the suite file."""
    seeds: list[Annotated[int, Field(ge=0)]] = Field(min_length=1)
    """Every cell of the grid runs once per seed."""
    axes: dict[str, dict[str, dict[str, Any]]] = Field(min_length=1)
    """Named axes, each a mapping of variant label to dotted overrides ({stopper: {gesp:
    {stopper.type: gesp, ...}}})."""
    set: dict[str, Any] = Field(default_factory=dict)
    """Dotted overrides applied to every run."""
