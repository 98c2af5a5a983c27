"""The shipped tasks' configs (a gym task, the 2D world, the arena), registered as a plugin's are.

Each is registered with ``register_task`` beside its problem class (imported on first use, so a
simulator loads only when a run needs it); ``task_union()`` is any registered task's config.
"""

from __future__ import annotations

from typing import Annotated, Any, Literal

from pydantic import Field, field_validator, model_validator

from gesp_evo.experiment.config.register import register_task
from gesp_evo.experiment.config.registered import union
from gesp_evo.experiment.config.strict import Strict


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


register_task("gym", GymTask, "gesp_evo.experiment.problems:GymProblem")
register_task("modular2d", Modular2DTask,
              "gesp_evo.experiment.problems_modular2d:Modular2DProblem", bodies=True)
register_task("arena", ArenaTask, "gesp_evo.experiment.problems_arena:ArenaProblem", bodies=True)


def task_union() -> Any:
    """Any registered task's config, by its ``type``."""
    return union("task")
