"""Experiment and suite configuration: YAML files validated by pydantic models.

Every model forbids unknown fields, so a typo is an error that names the field and the file.
``load_experiment(path, overrides)`` and ``load_suite(path)`` are the entry points; both raise
``ConfigError`` with a one-line message.
"""

from __future__ import annotations

import copy
from collections.abc import Iterator
from pathlib import Path
from typing import TYPE_CHECKING, Annotated, Any, Literal

import numpy as np
import yaml
from pydantic import BaseModel, ConfigDict, Field, ValidationError, field_validator, model_validator

from gesp_evo.errors import ConfigError
from gesp_evo.stopping import StopperError, resolve_grace
from gesp_evo.stopping.base import Direction
from gesp_evo.stopping.body import Median, NoGain, Percentile, Rungs


class Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True, use_attribute_docstrings=True)


# -- stoppers --------------------------------------------------------------------------------
class _StopperModel(Strict):
    """What every stopper config shares: its leaves, as ``Stopper.leaves`` gives a stopper's."""

    def leaves(self) -> Iterator[_StopperModel]:
        """The leaf configs in the order ``any_of`` asks them (itself, for a leaf)."""
        yield self


class NeverConfig(_StopperModel):
    type: Literal["never"]
    """Standard: never stop an evaluation early."""


class GESPConfig(_StopperModel):
    type: Literal["gesp"]
    """GESP, generalized early stopping (docs/stopping.md)."""
    t_grace: int | None = Field(default=None, ge=0)
    """Grace period in control steps: no stop before it (exactly one of this and grace_fraction)."""
    grace_fraction: float | None = Field(default=None, ge=0.0, lt=1.0)
    """Grace period as a fraction of the task's t_max (exactly one of this and t_grace)."""
    rule: Literal["paper", "simple"] = "paper"
    """``paper``: stop when max(f[t], f[t-g]) < min(ref[t], ref[t-g]); ``simple``: when f[t] <
    ref[t-g], as the original code ran."""
    k: float = Field(default=0.0, ge=0.0)
    """Modification 2: add k*t to the objective so it is monotone (0 = off)."""
    require_eligible: bool = True
    """Modification 1: an evaluation GESP cut short never becomes the reference (False: the original
    code's behaviour)."""

    @model_validator(mode="after")
    def _one_grace(self) -> GESPConfig:
        if (self.t_grace is None) == (self.grace_fraction is None):
            raise ValueError("give exactly one of t_grace and grace_fraction")
        return self


class ProgressRateConfig(_StopperModel):
    type: Literal["progress_rate"]
    """Stop when the objective falls behind a bound moving at ``rate`` per step (the 2D world's wall
    of death)."""
    rate: float
    """How fast the bound moves, objective units per step."""
    offset: float = 0.0
    """The bound's value at t = 0."""


class NoProgressConfig(_StopperModel):
    type: Literal["no_progress"]
    """Stop when the best-so-far objective has not improved for ``window`` steps."""
    window: int = Field(gt=0)
    """Steps without improvement that end the evaluation."""
    min_delta: float = Field(default=0.0, ge=0.0)
    """An improvement must exceed this to count."""


class ThresholdConfig(_StopperModel):
    type: Literal["threshold"]
    """Stop at the first step after ``after`` where the objective is worse than ``bound``."""
    bound: float
    """The objective value an evaluation must stay at or better than."""
    after: int = Field(default=0, ge=0)
    """Steps at the start during which the bound is not checked."""


class NoMovementConfig(_StopperModel):
    type: Literal["no_movement"]
    """Stop an arena robot that has stopped moving (``gesp_evo.stopping.NoMovement``)."""
    params: dict[str, Any] = Field(default_factory=dict)
    """Keyword arguments of NoMovement: after, max_moving_steps, min_displacement, key, window."""


class _BodyStopperModel(_StopperModel):
    """A body stopper (``gesp_evo.stopping.body``): a field left out takes the class's own
    default. The defaults live in the class signatures, not here, because the library API
    builds these stoppers without a config and must get the same rule; a config passes on only
    what it sets (``params``). Bounds are the classes' too: validating builds the stopper."""

    if TYPE_CHECKING:  # every subclass's ``Literal`` tag
        type: str

    def params(self) -> dict[str, Any]:
        """The parameters the config sets (``type`` and unset fields left out)."""
        return self.model_dump(exclude={"type"}, exclude_none=True)

    @model_validator(mode="after")
    def _builds(self) -> _BodyStopperModel:
        try:
            body_stopper_class(self.type)(**self.params())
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


class PercentileConfig(_BodyStopperModel):
    type: Literal["percentile"]
    """Stop a body worse than the q-th percentile of the earlier bodies at t."""
    q: float
    """The percentile, counted from the worse side, in (0, 100)."""
    startup: int | None = None
    """Finished bodies before any decision (None: Percentile's default)."""
    warmup: int | None = None
    """Decision points start after t = warmup (None: Percentile's default)."""
    interval: int | None = None
    """Inner evaluations between decision points (None: Percentile's default)."""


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


def body_stopper_class(name: str) -> Any:
    """The class of body stopper ``type: name`` (one table: the registry builds from it)."""
    return {"no_gain": NoGain, "percentile": Percentile, "median": Median, "rungs": Rungs}[name]


class AnyOfConfig(_StopperModel):
    type: Literal["any_of"]
    """Stop as soon as any of ``stoppers`` says stop."""
    stoppers: list[LeafStopperConfig] = Field(min_length=1)
    """The stoppers combined (no nested any_of)."""

    def leaves(self) -> Iterator[_StopperModel]:
        for s in self.stoppers:
            yield from s.leaves()


LeafStopperConfig = Annotated[
    NeverConfig
    | GESPConfig
    | ProgressRateConfig
    | NoProgressConfig
    | ThresholdConfig
    | NoMovementConfig
    | NoGainConfig
    | PercentileConfig
    | MedianConfig
    | RungsConfig,
    Field(discriminator="type"),
]
StopperConfig = Annotated[
    NeverConfig
    | GESPConfig
    | ProgressRateConfig
    | NoProgressConfig
    | ThresholdConfig
    | NoMovementConfig
    | NoGainConfig
    | PercentileConfig
    | MedianConfig
    | RungsConfig
    | AnyOfConfig,
    Field(discriminator="type"),
]
AnyOfConfig.model_rebuild()


# -- tasks -----------------------------------------------------------------------------------
class PolicyConfig(Strict):
    type: Literal["linear", "mlp", "neat"] = "linear"
    """The policy's form: a linear map, an MLP, or a NEAT network (with learner: neat)."""
    hidden: list[Annotated[int, Field(gt=0)]] = Field(default_factory=lambda: [16])
    """Hidden layer widths of the MLP."""


class GymTask(Strict):
    """A gymnasium control task with a parametric policy (classic control)."""

    type: Literal["gym"]
    """A gymnasium environment by id."""
    env_id: str
    """The gymnasium id, e.g. ``CartPole-v1`` or ``gesp_evo/SuperMarioTiles-v0``."""
    t_max: int = Field(gt=0)
    """Control steps per evaluation at most."""
    env_kwargs: dict[str, Any] = Field(default_factory=dict)
    """Keyword arguments passed to ``gymnasium.make``."""
    policy: PolicyConfig = Field(default_factory=PolicyConfig)
    """The parametric policy the learner searches."""
    random_starts: bool = True
    """True: each evaluation starts from the state its own seed gives; False: every evaluation (and
    re-evaluation) from one fixed state."""


class GenomeConfig(Strict):
    """A body encoding by its registered name (``gesp_evo.encodings.GENOMES``): registering a
    genome class there is all it takes for a config to name it."""

    type: str = "lsystem"
    """The registered encoding: lsystem, direct, cppn (2D bodies) or wheeled (arena bodies)."""
    params: dict[str, Any] = Field(default_factory=dict)
    """Keyword arguments of the encoding (e.g. wheeled: {wheels: [4, 4], sensors: [2, 2]})."""

    @field_validator("type")
    @classmethod
    def _registered(cls, value: str) -> str:
        from gesp_evo.encodings import body_encodings

        known = body_encodings()
        if value not in known:
            raise ValueError(f"unknown encoding {value!r} (known: {', '.join(known)})")
        return value


class Modular2DTask(Strict):
    """Evolve 2D modular creatures (body + oscillators) in the pymunk world."""

    type: Literal["modular2d"]
    """The 2D modular-creature world (docs/modular2d.md)."""
    terrain: str = "rough_seed4"
    """A shipped terrain name (gesp_evo/data/terrains) or a terrain YAML file."""
    t_max: int = Field(default=4800, gt=0)
    """Frames (1/50 s control steps) per evaluation at most."""
    reeval_t_max: int = Field(default=10000, gt=0)
    """Frames of a re-evaluation (no stopper, no kill), as the original's test mode."""
    genome: GenomeConfig = Field(default_factory=GenomeConfig)
    """The body encoding."""
    env_kwargs: dict[str, Any] = Field(default_factory=dict)
    """Keyword arguments of ``Modular2DEnv`` (e.g. iterations)."""

    @model_validator(mode="after")
    def _a_2d_encoding(self) -> Modular2DTask:
        if _encoding_task(self.genome.type) != "modular2d":
            raise ValueError(f"genome.type: {self.genome.type!r} encodes "
                             f"{_encoding_task(self.genome.type)} bodies, not 2D creatures")
        return self


def _encoding_task(kind: str) -> str:
    """The task family a registered body encoding decodes for (2D creatures unless it says)."""
    from gesp_evo.encodings import GENOMES

    return str(getattr(GENOMES.get(kind), "task", "modular2d"))


class ArenaTask(Strict):
    """Learn an Elman controller for the wheeled robot in an exploration arena; with ``genome``
    (a wheeled body encoding) the body can be evolved too, in a nested run."""

    type: Literal["arena"]
    """The exploration arena on PyBullet (docs/arena.md)."""
    arena: str = "obstacles"
    """A shipped arena name (gesp_evo/data/arenas) or an arena YAML file."""
    t_max: int = Field(default=300, gt=0)
    """Control steps per evaluation at most."""
    controller: Literal["elman", "feedforward"] = "elman"
    """The robot's network: Elman (recurrent, the paper's) or feedforward."""
    env_kwargs: dict[str, Any] = Field(default_factory=dict)
    """Keyword arguments of the arena environment (e.g. solver_iterations)."""
    genome: GenomeConfig | None = None
    """A wheeled body encoding, to evolve bodies in a nested run (None: the arena file's robot)."""

    @model_validator(mode="after")
    def _an_arena_encoding(self) -> ArenaTask:
        if self.genome is None:
            return self
        if _encoding_task(self.genome.type) != "arena":
            raise ValueError(f"genome.type: {self.genome.type!r} does not encode arena bodies "
                             f"(use wheeled)")
        from gesp_evo.encodings import GENOMES
        from gesp_evo.encodings.base import EncodingError

        check = getattr(GENOMES[self.genome.type], "check_params", None)
        try:
            if check is not None:
                check(**self.genome.params)
        except TypeError as exc:
            raise ValueError(f"genome.params: {exc}") from None
        except EncodingError as exc:
            raise ValueError(f"genome.params.{exc}") from None
        return self


TaskConfig = Annotated[GymTask | Modular2DTask | ArenaTask, Field(discriminator="type")]


# -- learners --------------------------------------------------------------------------------
from gesp_evo.evolvers.base import Censoring  # noqa: E402 (the one list of policies)


class CMAESConfig(Strict):
    type: Literal["cmaes"]
    """CMA-ES on pycma."""
    sigma0: float = Field(default=0.5, gt=0)
    """Initial step size."""
    popsize: int | None = Field(default=None, gt=1)
    """Population size (None: pycma's default, 4 + 3 ln n)."""
    censoring: Censoring = "value_at_stop"
    """What a stopped evaluation's partial fitness counts as (docs/learners.md)."""


class GenerationalConfig(Strict):
    type: Literal["generational"]
    """The paper's generational EA with tournament selection."""
    population: int = Field(default=100, gt=1)
    """Individuals per generation."""
    tournament: int = Field(default=4, gt=0)
    """Tournament size."""
    censoring: Censoring = "value_at_stop"
    """What a stopped evaluation's partial fitness counts as (docs/learners.md)."""


class MuLambdaConfig(Strict):
    type: Literal["mu_lambda"]
    """A (mu + lambda) evolution strategy."""
    mu: int = Field(default=10, gt=0)
    """Parents kept each generation."""
    lambda_: int = Field(default=40, gt=0, alias="lambda")
    """Offspring per generation (written ``lambda`` in YAML)."""
    censoring: Censoring = "value_at_stop"
    """What a stopped evaluation's partial fitness counts as (docs/learners.md)."""

    model_config = ConfigDict(extra="forbid", frozen=True, populate_by_name=True)

    @model_validator(mode="after")
    def _enough_offspring(self) -> MuLambdaConfig:
        if self.lambda_ < self.mu:
            raise ValueError(f"the population (lambda={self.lambda_}) is smaller than the parent "
                             f"count (mu={self.mu})")
        return self


class NIPESConfig(Strict):
    """NIPES (``gesp_evo.evolvers.nipes``); defaults are the arena experiment's
    (docs/nipes.md, "Parameters")."""

    type: Literal["nipes"]
    """NIPES: novelty-driven increasing-population CMA-ES (docs/nipes.md)."""
    sigma0: float = Field(default=1.0, gt=0)
    """Initial step size of each CMA-ES restart."""
    popsize: int = Field(default=10, gt=1)
    """Initial population size."""
    x0: list[float] | None = None
    """Initial mean (None: drawn from U[-1, 1]^n)."""
    novelty_ratio: float = Field(default=1.0, ge=0.0, le=1.0)
    """Novelty weight at the start of every phase."""
    novelty_decrement: float = Field(default=0.05, ge=0.0, le=1.0)
    """How much novelty_ratio falls each generation."""
    k: int = Field(default=15, gt=0)
    """Nearest neighbours in the novelty score."""
    novelty_threshold: float = Field(default=0.9, ge=0.0)
    """Novelty above which a descriptor always enters the archive."""
    archive_adding_prob: float = Field(default=0.4, ge=0.0, le=1.0)
    """Probability that any other descriptor enters the archive."""
    stagnation_length: int = Field(default=20, gt=1)
    """Window (generations) of the fitness-stagnation test that triggers a restart."""
    population_stagnation_threshold: float = Field(default=1e-5, ge=0.0)
    """Descriptor standard deviation under which a generation counts as stagnant."""
    incr_pop: int = Field(default=2, ge=1)
    """Lambda multiplier at each restart."""
    elitist_restart: bool = False
    """Restart from the best eligible candidate instead of the original rule."""
    censoring: Censoring = "value_at_stop"
    """What a stopped evaluation's partial fitness counts as (docs/learners.md)."""


# NEAT (``gesp_evo.evolvers.neat``): neat-python's names and Verma's Mario defaults
Activation = Literal["sigmoid", "relu", "tanh", "identity", "sin", "gauss"]


def _default_activation_options() -> list[Activation]:
    return ["sigmoid"]


class NEATMutationConfig(Strict):
    """``MutationSettings`` as a config block (same names, same defaults)."""

    conn_add_prob: float = Field(default=0.988, ge=0.0, le=1.0)
    """Probability that a mutation adds a connection."""
    conn_delete_prob: float = Field(default=0.146, ge=0.0, le=1.0)
    """Probability that a mutation deletes a connection."""
    node_add_prob: float = Field(default=0.25, ge=0.0, le=1.0)
    """Probability that a mutation adds a node (splitting a connection)."""
    node_delete_prob: float = Field(default=0.1, ge=0.0, le=1.0)
    """Probability that a mutation deletes a hidden node."""
    weight_init_stdev: float = Field(default=1.0, ge=0.0)
    """Standard deviation of a new connection's weight."""
    weight_mutate_rate: float = Field(default=0.46, ge=0.0, le=1.0)
    """Probability that a weight is perturbed."""
    weight_mutate_power: float = Field(default=0.825, ge=0.0)
    """Standard deviation of a weight perturbation."""
    weight_replace_rate: float = Field(default=0.0245, ge=0.0, le=1.0)
    """Probability that a weight is drawn anew."""
    weight_limit: float = Field(default=30.0, gt=0.0)
    """Weights are clamped to [-limit, limit]."""
    bias_init_stdev: float = Field(default=1.0, ge=0.0)
    """Standard deviation of a new node's bias."""
    bias_mutate_rate: float = Field(default=0.0509, ge=0.0, le=1.0)
    """Probability that a bias is perturbed."""
    bias_mutate_power: float = Field(default=2.093, ge=0.0)
    """Standard deviation of a bias perturbation."""
    bias_replace_rate: float = Field(default=0.1, ge=0.0, le=1.0)
    """Probability that a bias is drawn anew."""
    bias_limit: float = Field(default=30.0, gt=0.0)
    """Biases are clamped to [-limit, limit]."""
    enabled_mutate_rate: float = Field(default=0.01, ge=0.0, le=1.0)
    """Probability that a connection's enabled flag flips."""
    activation_default: Activation = "relu"
    """The activation function of a new node."""
    activation_options: list[Activation] = Field(default_factory=_default_activation_options)
    """The activations a mutation may switch a node to."""
    activation_mutate_rate: float = Field(default=0.01, ge=0.0, le=1.0)
    """Probability that a node's activation is switched."""


class NEATConfig(Strict):
    """``learner: {type: neat, ...}``; needs a gym task with ``policy: {type: neat}``. Defaults
    are Verma's neat-python config for Mario (population 150, unconnected start, ...)."""

    type: Literal["neat"]
    """NEAT (docs/neat.md)."""
    population: int = Field(default=150, gt=1)
    """Genomes per generation."""
    initial_connection: Literal["unconnected", "full"] = "unconnected"
    """The first genomes: no connections, or every input connected to every output."""
    compatibility_threshold: float = Field(default=3.0, gt=0.0)
    """Compatibility distance beyond which a genome founds a new species."""
    c_disjoint: float = Field(default=2.0, ge=0.0)
    """Weight of disjoint and excess genes in the compatibility distance."""
    c_weight: float = Field(default=0.5, ge=0.0)
    """Weight of matching genes' differences in the compatibility distance."""
    elitism: int = Field(default=2, ge=0)
    """Best genomes of each species kept unchanged."""
    survival_threshold: float = Field(default=0.1, gt=0.0, le=1.0)
    """Share of each species (its best) allowed to breed."""
    min_species_size: int = Field(default=2, ge=1)
    """Offspring a species gets at least."""
    max_stagnation: int = Field(default=15, gt=0)
    """Generations without improvement after which a species is dropped."""
    species_elitism: int = Field(default=2, ge=0)
    """Best species never dropped for stagnation."""
    reset_on_extinction: bool = True
    """Start a fresh population when every species is gone."""
    mutation: NEATMutationConfig = Field(default_factory=NEATMutationConfig)
    """The mutation parameters (neat-python's DefaultGenome)."""
    censoring: Censoring = "value_at_stop"
    """What a stopped evaluation's partial fitness counts as (docs/learners.md)."""

    def build(self, n_inputs: int, n_outputs: int, rng: np.random.Generator,
              direction: str = "maximize") -> Any:
        """The learner this config describes (``gesp_evo.evolvers.neat.NEAT``)."""
        from gesp_evo.evolvers.neat import NEAT, MutationSettings

        kw = self.model_dump(exclude={"type", "mutation"})
        return NEAT(n_inputs, n_outputs, rng, mutation=MutationSettings(**self.mutation.model_dump()),
                    direction=direction, **kw)


LearnerConfig = Annotated[
    CMAESConfig | GenerationalConfig | MuLambdaConfig | NIPESConfig | NEATConfig,
    Field(discriminator="type"),
]


# -- run controls ----------------------------------------------------------------------------
class BudgetConfig(Strict):
    """When a run ends: whichever limit is reached first (checked between generations)."""

    steps: int | None = Field(default=None, gt=0)
    """Simulated control steps, summed over every evaluation."""
    evaluations: int | None = Field(default=None, gt=0)
    """Evaluations (in a nested run: bodies' inner evaluations)."""
    wall_seconds: float | None = Field(default=None, gt=0)
    """Wall-clock seconds."""
    generations: int | None = Field(default=None, gt=0)
    """Generations of the (outer) learner."""

    @model_validator(mode="after")
    def _some_limit(self) -> BudgetConfig:
        if all(v is None for v in (self.steps, self.evaluations, self.wall_seconds, self.generations)):
            raise ValueError("set at least one of steps, evaluations, wall_seconds, generations")
        return self


class ExecutorConfig(Strict):
    type: Literal["serial", "process", "ray"] = "serial"
    """Where evaluations run: this process, a local process pool, or Ray."""
    workers: int = Field(default=1, gt=0)
    """Worker processes (process and ray executors)."""
    address: str | None = None
    """The Ray cluster's address (``auto``: an existing one; None: start a local one)."""
    speculative: bool = False
    """Sequential (``stopper_sync: 1``) GESP on parallel workers: evaluate speculatively, replay in
    order (``gesp_evo.experiment.speculative``); the store equals a serial run's."""
    window: int | None = Field(default=None, gt=0)
    """Speculative: evaluations dispatched and not yet replayed, at most (None: 8 per worker; a free
    worker always gets the next one, this bounds how stale its stopper may be)."""


class OutputConfig(Strict):
    keep_curves: bool = False
    """Store every evaluation's objective curve in the store (float32)."""
    checkpoint_every: int = Field(default=1, gt=0)
    """Generations between checkpoints (for gesp-evo resume)."""
    shadow: bool = False
    """A shadow run never stops (whatever ``stopper`` says) and keeps every evaluation's whole curve
    losslessly, so ``gesp-evo shadow`` can replay any stopper on it offline."""


class ReevaluationConfig(Strict):
    """Re-evaluate without any stopper: each generation's best and/or the final best."""

    each_generation: bool = False
    """Re-evaluate each generation's best."""
    final_episodes: int = Field(default=0, ge=0)
    """Episodes of the final best's re-evaluation (0: none)."""


class InnerBudgetConfig(Strict):
    """A body's inner learning budget: exactly one of ``evaluations`` and ``steps``, or
    ``share`` (a body may simulate at most ``share * budget.steps`` steps of the run's budget)
    alone or with either of them: whichever limit comes first ends the body's learning."""

    evaluations: int | None = Field(default=None, gt=0)
    """Inner evaluations per body."""
    steps: int | None = Field(default=None, gt=0)
    """Simulated steps per body."""
    share: float | None = Field(default=None, gt=0.0, le=1.0)
    """At most ``round(share * budget.steps)`` simulated steps per body (needs budget.steps)."""

    @model_validator(mode="after")
    def _one_limit(self) -> InnerBudgetConfig:
        if self.evaluations is not None and self.steps is not None:
            raise ValueError("give exactly one of evaluations and steps")
        if self.evaluations is None and self.steps is None and self.share is None:
            raise ValueError("give exactly one of evaluations and steps (or share)")
        return self


class AuditConfig(Strict):
    """The false-stop audit: every ``every``-th body a body stopper halted (in submission
    order) learns on, in shadow, to the end of its inner budget (docs/nested.md)."""

    every: int = Field(gt=0)
    """Audit every ``every``-th halted body."""


class RetrainConfig(Strict):
    """Two-phase option: after the outer loop, learn the best ``best`` bodies again with
    ``evaluations`` inner evaluations and no stopping at either level."""

    best: int = Field(default=3, gt=0)
    """How many of the best bodies to learn again."""
    evaluations: int = Field(gt=0)
    """Inner evaluations of each retraining."""


class NestedConfig(Strict):
    """Bodies evolved by ``learner``; each body's controller learned by ``nested.learner``.

    ``stopper`` (top level) cuts every inner evaluation; ``body_stopper`` watches each body's
    learning curve (t = inner evaluation, f = best eligible inner fitness so far) and halts the
    learning of a hopeless body (two-level stopping, off by default)."""

    learner: LearnerConfig
    """The inner learner, fresh for every body: cmaes, mu_lambda, generational or nipes."""
    budget: InnerBudgetConfig
    """Each body's inner learning budget."""
    body_stopper: StopperConfig | None = None
    """Two-level stopping: a stopper fed each body's learning curve (None: off)."""
    body_stopper_sync: int | None = Field(default=None, gt=0)
    """Bodies between outer-stopper updates (None = a whole outer generation)."""
    init: Literal["random", "inherit", "archive"] = "random"
    """A body's first controller: random; ``inherit`` its parent's best (mapped onto its own
    controller space); ``archive`` the best controller learned so far for a body of its type (same
    controller shape, e.g. wheels and sensors), frozen per outer generation."""
    body_fitness: Literal["best", "reevaluated"] = "best"
    """A body's fitness: its best eligible inner fitness, or that controller re-evaluated without
    stopping."""
    vector_sigma: float = Field(default=0.1, gt=0)
    """Mutation step of vector genomes (inner ``mu_lambda`` / ``generational``), normalised
    units."""
    retrain: RetrainConfig | None = None
    """A second phase after the outer loop (None: off)."""
    audit: AuditConfig | None = None
    """The false-stop audit of halted bodies (needs a body_stopper; None: off)."""

    @model_validator(mode="after")
    def _two_level_needs_evaluations(self) -> NestedConfig:
        if self.audit is not None and self.body_stopper is None:
            raise ValueError("audit: audits bodies a body stopper halted, so it needs a "
                             "body_stopper")
        if self.body_stopper is None:
            return self
        for s in self.body_stopper.leaves():
            # GESP pads its reference to the curve's t_max; the body stoppers need none (a
            # share or a step budget has no fixed count: inner evaluations a stopper cuts short
            # leave room for more of them)
            if isinstance(s, GESPConfig):
                if self.budget.evaluations is None:
                    raise ValueError("body_stopper: two-level stopping needs budget.evaluations "
                                     "for gesp (the learning curve's t_max); no_gain, "
                                     "percentile, median and rungs need none")
                try:
                    resolve_grace(self.budget.evaluations, s.t_grace, s.grace_fraction)
                except StopperError as exc:
                    raise ValueError(f"body_stopper: {exc}") from None
        return self

    def share_steps(self, run_steps: int | None) -> int | None:
        """The inner steps a body may simulate under ``budget.share`` (None: no such limit):
        ``share * run_steps`` rounded to the nearest step (0.0003 * 10**7 is 2999.9999... in
        floating point and means 3000), at least 1."""
        if self.budget.share is None or run_steps is None:
            return None
        return max(1, round(self.budget.share * run_steps))


#: task types whose bodies can be evolved with a learned controller
NESTED_TASKS: tuple[str, ...] = ("modular2d", "arena")


class ExperimentConfig(Strict):
    name: str = "experiment"
    """The run's name (its default directory is runs/<name>)."""
    seed: int = Field(default=0, ge=0)
    """The root of every random stream of the run (numpy SeedSequence)."""
    direction: Direction = "maximize"
    """Whether the objective is maximised or minimised."""
    task: TaskConfig
    """What is evaluated: a gym task, the 2D world or an arena."""
    learner: LearnerConfig
    """The learner (in a nested run: the outer one, over body genomes)."""
    stopper: StopperConfig = Field(default_factory=lambda: NeverConfig(type="never"))
    """Cuts evaluations short (in a nested run: every inner evaluation)."""
    budget: BudgetConfig
    """When the run ends."""
    executor: ExecutorConfig = Field(default_factory=ExecutorConfig)
    """Where evaluations run."""
    output: OutputConfig = Field(default_factory=OutputConfig)
    """What the store keeps."""
    reevaluate: ReevaluationConfig = Field(default_factory=ReevaluationConfig)
    """Re-evaluations without any stopper."""
    stopper_sync: int | None = Field(default=None, gt=0)
    """Evaluations between stopper updates: None = once per generation (most parallel); 1 = after
    every evaluation, as the original sequential experiments did. Results depend on this number,
    never on the executor or its number of workers."""
    nested: NestedConfig | None = None
    """Nested morphology evolution (bodies outside, controllers learned inside); None = flat."""

    @model_validator(mode="after")
    def _speculation_fits(self) -> ExperimentConfig:
        if self.executor.speculative and self.stopper_sync != 1:
            raise ValueError("executor.speculative: replays the sequential run, so it needs "
                             f"stopper_sync: 1 (got {self.stopper_sync})")
        if self.executor.speculative and self.nested is not None:
            raise ValueError("executor.speculative: nested runs parallelise over bodies (each "
                             "body's inner evaluations run where the body runs)")
        return self

    @model_validator(mode="after")
    def _nested_fits(self) -> ExperimentConfig:
        if self.nested is None:
            if (self.task.type == "arena" and self.task.genome is not None
                    and self.learner.type in _genome_learners()):
                raise ValueError("learner: a flat arena run learns controller vectors (cmaes, "
                                 "nipes); evolving its bodies needs a nested: section")
            return self
        if self.output.shadow:
            raise ValueError("output.shadow: shadow runs replay flat evaluations; a nested run's "
                             "inner curves are not kept whole")
        if self.task.type not in NESTED_TASKS:
            raise ValueError(f"nested: task.type={self.task.type!r} has no body to evolve "
                             f"(nested runs: {', '.join(NESTED_TASKS)})")
        if self.task.type == "arena" and self.task.genome is None:
            raise ValueError("nested: task.genome: evolving arena bodies needs a body encoding "
                             "(task.genome: {type: wheeled})")
        if self.nested.init == "archive" and self.task.type != "arena":
            raise ValueError("nested.init: archive keys controllers by body type, which only "
                             "arena bodies have (use inherit)")
        if self.learner.type not in _genome_learners():
            raise ValueError(f"learner: a nested run evolves body genomes with "
                             f"{' or '.join(_genome_learners())}, not {self.learner.type}")
        return self

    @model_validator(mode="after")
    def _body_stopping_fits(self) -> ExperimentConfig:
        for s in self.stopper.leaves():
            if isinstance(s, _BodyStopperModel):
                raise ValueError(f"stopper: {s.type} is a body stopper: it watches a body's "
                                 "learning curve (nested.body_stopper), not an evaluation")
        nested = self.nested
        if nested is None:
            return self
        if nested.budget.share is not None and self.budget.steps is None:
            raise ValueError("nested.budget.share: a share of the run's step budget needs "
                             "budget.steps")
        return self

    @model_validator(mode="after")
    def _grace_fits(self) -> ExperimentConfig:
        for s in self.stopper.leaves():
            if isinstance(s, GESPConfig):
                try:
                    resolve_grace(self.task.t_max, s.t_grace, s.grace_fraction)
                except StopperError as exc:
                    raise ValueError(f"stopper: {exc}") from None
        return self


def _genome_learners() -> tuple[str, ...]:
    """The learners that search genomes, as the registry has them (imported late: the registry
    builds from these models)."""
    from gesp_evo.experiment.registry import genome_learner_types

    return genome_learner_types()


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


# -- loading ---------------------------------------------------------------------------------
def _read_yaml(path: str | Path) -> dict[str, Any]:
    p = Path(path)
    if p.is_dir():
        raise ConfigError(f"{p}: is a directory, not a config file")
    if not p.is_file():
        raise ConfigError(f"config file not found: {p}")
    try:
        data = yaml.safe_load(p.read_text())
    except UnicodeDecodeError:
        raise ConfigError(f"{p}: not UTF-8 text") from None
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f" (line {mark.line + 1})" if mark is not None else ""
        raise ConfigError(f"{p}: not valid YAML{where}") from None
    if not isinstance(data, dict):
        raise ConfigError(f"{p}: the top level must be a mapping")
    return data


def _tags(union: Any) -> set[str]:
    """The ``type`` tags of a discriminated union (read off the models: one list of names)."""
    from typing import get_args

    members = get_args(get_args(union)[0])
    return {m.model_fields["type"].annotation.__args__[0] for m in members}


_UNION_TAGS = _tags(StopperConfig) | _tags(TaskConfig) | _tags(LearnerConfig)


def format_error(exc: ValidationError, source: str) -> str:
    """One line: ``file: field.path: what is wrong``. Union tags are dropped from the path."""
    errors = exc.errors()
    err = errors[0]
    loc = ".".join(str(x) for x in err["loc"] if x not in _UNION_TAGS)
    msg = err["msg"].removeprefix("Value error, ")
    if err["type"] == "extra_forbidden":
        msg = "unknown field"
    more = f" (and {len(errors) - 1} more)" if len(errors) > 1 else ""
    return f"{source}: {loc}: {msg}{more}" if loc else f"{source}: {msg}{more}"


def parse_override(item: str) -> tuple[str, Any]:
    """``a.b=c`` -> ("a.b", c), with c parsed as a YAML scalar (numbers, booleans, lists)."""
    if "=" not in item:
        raise ConfigError(f"--set expects key=value, got {item!r}")
    key, raw = item.split("=", 1)
    key = key.strip()
    if not key:
        raise ConfigError(f"--set expects key=value, got {item!r}")
    try:
        value = yaml.safe_load(raw) if raw.strip() else ""
    except yaml.YAMLError:
        value = raw
    return key, value


def apply_overrides(data: dict[str, Any], overrides: dict[str, Any]) -> dict[str, Any]:
    """Set dotted keys in a nested dict (a copy is returned). A value that is a mapping under a
    key whose current value is a mapping with a different ``type`` replaces it whole."""
    out = copy.deepcopy(data)
    for dotted, value in overrides.items():
        node = out
        parts = dotted.split(".")
        for part in parts[:-1]:
            nxt = node.get(part)
            if not isinstance(nxt, dict):
                nxt = {}
                node[part] = nxt
            node = nxt
        node[parts[-1]] = copy.deepcopy(value)
    return out


def validate_experiment(data: dict[str, Any], source: str) -> ExperimentConfig:
    try:
        return ExperimentConfig.model_validate(data)
    except ValidationError as exc:
        raise ConfigError(format_error(exc, source)) from None


#: Task fields that may name a file (a terrain or arena YAML) rather than a shipped name.
_FILE_FIELDS = ("terrain", "arena")


def anchor_paths(data: dict[str, Any], config_dir: Path) -> dict[str, Any]:
    """Resolve relative file paths in ``task`` against the directory of the config naming them.

    A config that says ``arena: my_arena.yaml`` means the file beside it, whatever directory
    the command runs from. A value is rewritten to an absolute path only when it looks like a
    path (a YAML suffix or a separator) and that file exists beside the config; shipped names
    (``rough_seed4``) and paths relative to the working directory are left as they are.
    """
    task = data.get("task")
    if not isinstance(task, dict):
        return data
    for key in _FILE_FIELDS:
        value = task.get(key)
        if not isinstance(value, str) or not value:
            continue
        p = Path(value)
        if p.is_absolute() or (p.suffix not in (".yaml", ".yml") and len(p.parts) < 2):
            continue
        beside = config_dir / p
        if beside.is_file():
            task[key] = str(beside.resolve())
    return data


def load_experiment(
    path: str | Path, overrides: dict[str, Any] | None = None
) -> tuple[ExperimentConfig, dict[str, Any]]:
    """Read, override and validate an experiment file; returns the model and the raw dict.

    Relative terrain and arena file paths are taken relative to the config file
    (:func:`anchor_paths`)."""
    data = apply_overrides(_read_yaml(path), overrides or {})
    data = anchor_paths(data, Path(path).resolve().parent)
    return validate_experiment(data, str(path)), data


def load_suite(path: str | Path) -> tuple[SuiteConfig, Path]:
    """Read and validate a suite file; returns it and the resolved base experiment path."""
    data = _read_yaml(path)
    try:
        suite = SuiteConfig.model_validate(data)
    except ValidationError as exc:
        raise ConfigError(format_error(exc, str(path))) from None
    base = (Path(path).parent / suite.base).resolve()
    if not base.is_file():
        raise ConfigError(f"{path}: base: experiment file not found: {base}")
    return suite, base


def expand_suite(
    suite: SuiteConfig, base: Path, source: str
) -> list[tuple[str, dict[str, str], ExperimentConfig, dict[str, Any]]]:
    """Every (run name, variant labels, config, raw dict) of the grid, validated up front so a
    bad cell fails before anything runs."""
    base_data = anchor_paths(_read_yaml(base), base.parent)
    suite_dir = Path(source).resolve().parent
    cells: list[list[tuple[str, str, dict[str, Any]]]] = [[]]
    for axis, variants in suite.axes.items():
        if not variants:
            raise ConfigError(f"{source}: axes.{axis}: needs at least one variant")
        cells = [c + [(axis, label, ov)] for c in cells for label, ov in variants.items()]
    runs = []
    for cell in cells:
        labels = {axis: label for axis, label, _ in cell}
        for seed in suite.seeds:
            data = base_data
            for _, _, ov in cell:
                data = apply_overrides(data, ov)
            data = apply_overrides(data, {**suite.set, "seed": seed})
            data = anchor_paths(data, suite_dir)  # paths the suite itself names
            # one directory per run: labels joined, path separators replaced
            name = "__".join(label.replace("/", "-").replace("\\", "-")
                             for label in labels.values()) + f"__seed{seed}"
            data["name"] = name
            cfg = validate_experiment(data, f"{source} [{name}]")
            runs.append((name, labels, cfg, data))
    return runs
