"""The shipped stoppers' configs, registered as a plugin's are (``register_stopper``).

Each model names its class's constructor parameters; building one is the platform's generic
construction (``gesp_evo.experiment.registry.build_stopper``). ``any_of`` is the one composite:
its ``stoppers`` are any registered leaves.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Iterator
from typing import Any, Literal

from pydantic import Field, model_validator

from gesp_evo.experiment.config.register import register_stopper
from gesp_evo.experiment.config.registered import TABLES, depends, union
from gesp_evo.experiment.config.stopper_base import StopperModel
from gesp_evo.stopping import GESP, NeverStop, NoProgress, ProgressRate, StopperError, Threshold
from gesp_evo.stopping.body import Median, NoGain, Percentile, Rungs
from gesp_evo.stopping.risk import LADDERS, Ladder

#: what a risk budget's field says (its bounds are pydantic's: gt 0, lt 1)
_RISK_DOC = ("A risk budget in (0, 1): the knob is not fixed but moved along its ladder by the "
             "audits' false-stop rate, from the knob's value when one is given, else from the "
             "stopper's default (docs/stopping.md, Risk budget; None: off).")


def _knob_given(model: StopperModel, knob_fields: tuple[str, ...]) -> None:
    """Under a risk budget, the knob given is where the walk starts: it must be the ladder's
    knob and one of its settings (one line otherwise)."""
    if getattr(model, "risk", None) is None:
        return
    ladder = LADDERS[model.type]
    for f in knob_fields:
        value = getattr(model, f)
        if value is None:
            continue
        settings = ", ".join(f"{v:g}" for v in ladder.settings)
        if f != ladder.knob:
            raise ValueError(f"risk: a risk budget moves {ladder.knob} along its ladder "
                             f"({settings}); give its start as {ladder.knob}, not {f}")
        if float(value) not in ladder.settings:
            raise ValueError(f"risk: {ladder.knob} = {value:g} is where the walk would start, "
                             f"and it must be one of its ladder's settings: {settings}")


def start_index(model: StopperModel) -> int:
    """The ladder index a risk budget's walk starts at: its knob's setting when the config
    gives one, else the ladder's documented start (the stopper's default)."""
    ladder = LADDERS[model.type]
    value = getattr(model, ladder.knob, None)
    return ladder.start if value is None else ladder.settings.index(float(value))


class NeverConfig(StopperModel):
    type: Literal["never"]
    """Standard: never stop an evaluation early."""


class GESPConfig(StopperModel):
    type: Literal["gesp"]
    """GESP, generalized early stopping (docs/stopping.md)."""
    t_grace: int | None = Field(default=None, ge=0)
    """Grace period in control steps: no stop before it (at most one of this and grace_fraction;
    neither: GESP's default fraction, docs/stopping.md Defaults)."""
    grace_fraction: float | None = Field(default=None, ge=0.0, lt=1.0)
    """Grace period as a fraction of the task's t_max (at most one of this and t_grace)."""
    rule: Literal["paper", "simple"] | None = None
    """``simple``: stop when f[t] < ref[t-g], as the original code ran; ``paper``: when max(f[t],
    f[t-g]) < min(ref[t], ref[t-g]), as the paper states it (None: GESP's default rule, and the
    paper's under a risk budget; docs/stopping.md Defaults)."""
    k: float = Field(default=0.0, ge=0.0)
    """Modification 2: add k*t to the objective so it is monotone (0 = off)."""
    require_eligible: bool = True
    """Modification 1: an evaluation GESP cut short never becomes the reference (False: the original
    code's behaviour)."""
    risk: float | None = Field(default=None, gt=0.0, lt=1.0, description=_RISK_DOC)

    @model_validator(mode="after")
    def _one_grace(self) -> GESPConfig:
        _knob_given(self, ("t_grace", "grace_fraction"))
        if self.t_grace is not None and self.grace_fraction is not None:
            raise ValueError("give at most one of t_grace and grace_fraction")
        return self

    def arguments(self) -> dict[str, Any]:
        """The constructor's keywords; a rule left out takes GESP's own default (one copy)."""
        arguments = super().arguments()
        if arguments["rule"] is None:
            del arguments["rule"]
        return arguments


class ProgressRateConfig(StopperModel):
    type: Literal["progress_rate"]
    """Stop when the objective falls behind a bound moving at ``rate`` per step (the 2D world's wall
    of death)."""
    rate: float
    """How fast the bound moves, objective units per step."""
    offset: float = 0.0
    """The bound's value at t = 0."""


class NoProgressConfig(StopperModel):
    type: Literal["no_progress"]
    """Stop when the best-so-far objective has not improved for ``window`` steps."""
    window: int = Field(gt=0)
    """Steps without improvement that end the evaluation."""
    min_delta: float = Field(default=0.0, ge=0.0)
    """An improvement must exceed this to count."""


class ThresholdConfig(StopperModel):
    type: Literal["threshold"]
    """Stop at the first step after ``after`` where the objective is worse than ``bound``."""
    bound: float
    """The objective value an evaluation must stay at or better than."""
    after: int = Field(default=0, ge=0)
    """Steps at the start during which the bound is not checked."""


class NoMovementConfig(StopperModel):
    type: Literal["no_movement"]
    """Stop an arena robot that has stopped moving (``gesp_evo.stopping.NoMovement``)."""
    params: dict[str, Any] = Field(default_factory=dict)
    """Keyword arguments of NoMovement: after, max_moving_steps, min_displacement, key, window."""

    def arguments(self) -> dict[str, Any]:
        return dict(self.params)


class _BodyStopperModel(StopperModel):
    """A body stopper (``gesp_evo.stopping.body``): a field left out takes the class's own
    default. The defaults live in the class signatures, not here, because the library API
    builds these stoppers without a config and must get the same rule; a config passes on only
    what it sets (``arguments``). Bounds are the classes' too: validating builds the stopper."""

    def arguments(self) -> dict[str, Any]:
        """The parameters the config sets (``type``, ``risk`` and unset fields left out)."""
        return self.model_dump(exclude={"type", "risk"}, exclude_none=True)

    @model_validator(mode="after")
    def _builds(self) -> _BodyStopperModel:
        arguments = self.arguments()
        if getattr(self, "risk", None) is not None:  # built at the walk's start
            ladder = LADDERS[self.type]
            _knob_given(self, (ladder.knob,))
            arguments[ladder.knob] = ladder.setting(start_index(self))
        try:
            TABLES["stopper"][self.type].resolved()(**arguments)
        except StopperError as exc:
            raise ValueError(str(exc)) from None
        return self


class NoGainConfig(_BodyStopperModel):
    type: Literal["no_gain"]
    """Stop a body whose learning curve has not risen since ``round(ratio * t)``."""
    ratio: float | None = None
    """Where to look back, in (0, 1) (None: NoGain's default)."""
    grace: int | None = None
    """No decision at t <= grace (None: NoGain's default)."""
    risk: float | None = Field(default=None, gt=0.0, lt=1.0, description=_RISK_DOC)


class PercentileConfig(_BodyStopperModel):
    type: Literal["percentile"]
    """Stop a body worse than the q-th percentile of the earlier bodies at t."""
    q: float | None = None
    """The percentile, counted from the worse side, in (0, 100) (None: Percentile's default,
    docs/stopping.md Defaults)."""
    startup: int | None = None
    """Finished bodies before any decision (None: Percentile's default)."""
    warmup: int | None = None
    """Decision points start after t = warmup (None: Percentile's default)."""
    interval: int | None = None
    """Inner evaluations between decision points (None: Percentile's default)."""
    risk: float | None = Field(default=None, gt=0.0, lt=1.0, description=_RISK_DOC)


class MedianConfig(_BodyStopperModel):
    type: Literal["median"]
    """Percentile with q = 50."""
    startup: int | None = None
    """Finished bodies before any decision (None: Median's default)."""
    warmup: int | None = None
    """Decision points start after t = warmup (None: Median's default)."""
    interval: int | None = None
    """Inner evaluations between decision points (None: Median's default)."""


class RungsConfig(_BodyStopperModel):
    type: Literal["rungs"]
    """Asynchronous successive halving at t = min_resource * eta**k."""
    min_resource: int | None = None
    """The first rung (None: Rungs' default)."""
    eta: int | None = None
    """Reduction factor, an integer >= 2 (None: Rungs' default)."""
    startup: int | None = None
    """Finished bodies before any decision (None: Rungs' default)."""
    risk: float | None = Field(default=None, gt=0.0, lt=1.0, description=_RISK_DOC)


class AnyOfConfig(StopperModel):
    type: Literal["any_of"]
    """Stop as soon as any of ``stoppers`` says stop."""
    stoppers: list[StopperModel] = Field(min_length=1)
    """The stoppers combined (no nested any_of)."""

    def leaves(self) -> Iterator[StopperModel]:
        for s in self.stoppers:
            yield from s.leaves()


register_stopper("never", NeverStop, model=NeverConfig)
register_stopper("gesp", GESP, model=GESPConfig)
register_stopper("progress_rate", ProgressRate, model=ProgressRateConfig)
register_stopper("no_progress", NoProgress, model=NoProgressConfig)
register_stopper("threshold", Threshold, model=ThresholdConfig)
register_stopper("no_movement", "gesp_evo.stopping.no_movement:NoMovement",
                 model=NoMovementConfig)
register_stopper("no_gain", NoGain, model=NoGainConfig, body=True)
register_stopper("percentile", Percentile, model=PercentileConfig, body=True)
register_stopper("median", Median, model=MedianConfig, body=True)
register_stopper("rungs", Rungs, model=RungsConfig, body=True)


def risk_leaves(cfg: StopperModel) -> list[tuple[str, float]]:
    """The ``(type, risk)`` of each leaf of a stopper config that carries a risk budget."""
    return [(s.type, float(r)) for s in cfg.leaves() if (r := getattr(s, "risk", None)) is not None]


def check_risk(cfg: StopperModel, field: str, audit: str, audited: bool) -> None:
    """Refuse a risk budget a level cannot hold: two in one ``any_of``, or one without the
    level's audit (``audit``, the config key that would add it). Raises ValueError."""
    risky = risk_leaves(cfg)
    if len(risky) > 1:
        raise ValueError(f"{field}: risk: one risk budget per level: give risk to one stopper "
                         "of the any_of")
    if risky and not audited:
        raise ValueError(f"{field}: risk: a risk budget needs audits: add {audit}: {{every: k}}")


def risk_budget(cfg: StopperModel) -> tuple[Ladder, float] | None:
    """The ladder (starting where the config's knob says, if it gives one) and risk of a
    stopper config's risk budget (None: it has none)."""
    leaf = next((s for s in cfg.leaves() if getattr(s, "risk", None) is not None), None)
    if leaf is None:
        return None
    return (dataclasses.replace(LADDERS[leaf.type], start=start_index(leaf)),
            float(leaf.risk))  # type: ignore[attr-defined]


def at_setting(cfg: StopperModel, value: float) -> StopperModel:
    """``cfg`` with its risk budget's knob fixed at ``value`` (and no risk left): what a
    generation under the budget builds its stopper from. A parameter the config leaves out takes
    the ladder's value under a budget (``Ladder.under_budget``: GESP's rule), else its default."""
    if isinstance(cfg, AnyOfConfig):
        return cfg.model_copy(update={"stoppers": [at_setting(s, value) for s in cfg.stoppers]})
    if getattr(cfg, "risk", None) is None:
        return cfg
    ladder = LADDERS[cfg.type]
    knob = int(value) if isinstance(ladder.settings[0], int) else float(value)
    unset = {k: v for k, v in ladder.under_budget.items() if getattr(cfg, k) is None}
    return cfg.model_copy(update={ladder.knob: knob, "risk": None, **unset})


def leaf_union() -> Any:
    """Any registered leaf stopper's config, by its ``type``."""
    return union("stopper")


def stopper_union() -> Any:
    """Any stopper config: a registered leaf, or ``any_of`` of leaves."""
    return union("stopper", AnyOfConfig)


depends(AnyOfConfig, "stoppers", lambda: list[leaf_union()])  # type: ignore[misc]
