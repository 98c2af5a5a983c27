"""Evolvable MuJoCo walkers: a genome of limb lengths and widths written into gymnasium's own
Hopper model, each body's linear policy learned inside a nested run (the co-adaptation task of
Luck et al., CoRL 2019, on gymnasium's models).

A :class:`LimbGenome` holds eight numbers in ``[-1, 1]``: the length and the width scale of the
torso, thigh, leg and foot, each ``2 ** (value / 2)`` (0.71x to 1.41x the original). The
problem writes the scaled chain into Hopper-v5's MJCF (``xml_file``: every body placed where
its parent's capsule ends, the start height and the healthy height range scaled with the
legs), so the observation and action spaces are the original's and one linear policy shape
fits every body. ``f[t]`` is the cumulative reward, as for the shipped MuJoCo tasks.
"""

from __future__ import annotations

import hashlib
import os
import tempfile
import xml.etree.ElementTree as ET
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any, ClassVar, Literal

import numpy as np
from pydantic import BaseModel, ConfigDict, Field

from gesp_evo.errors import EncodingError
from gesp_evo.evaluation import Evaluation, rollout
from gesp_evo.experiment import Problem
from gesp_evo.experiment.faults import inject
from gesp_evo.stopping import Stopper

LIMBS = ("torso", "thigh", "leg", "foot")
#: Hopper-v5's half-lengths and radii of the limbs' capsules, the foot's height above the floor
HALF = {"torso": 0.2, "thigh": 0.225, "leg": 0.25, "foot": 0.195}
RADIUS = {"torso": 0.05, "thigh": 0.05, "leg": 0.04, "foot": 0.06}
ANKLE = 0.1


@dataclass(frozen=True)
class LimbGenome:
    """Length and width scales of the walker's limbs, in the box ``[-1, 1]^8``."""

    kind: ClassVar[str] = "walker_limbs"
    decodes_body: ClassVar[bool] = True
    task: ClassVar[str] = "walker"
    values: tuple[float, ...]
    sigma: float = 0.2

    def __post_init__(self) -> None:
        if len(self.values) != 2 * len(LIMBS):
            raise EncodingError(f"walker genome: needs {2 * len(LIMBS)} values")

    @classmethod
    def random(cls, rng: np.random.Generator) -> LimbGenome:
        return cls(tuple(float(v) for v in rng.uniform(-1.0, 1.0, 2 * len(LIMBS))))

    def mutate(self, rng: np.random.Generator) -> LimbGenome:
        moved = np.clip(np.asarray(self.values) + rng.normal(0.0, self.sigma, len(self.values)),
                        -1.0, 1.0)
        return LimbGenome(tuple(float(v) for v in moved), self.sigma)

    def decode(self) -> dict[str, tuple[float, float]]:
        """limb -> (length scale, width scale)."""
        s = 2.0 ** (np.asarray(self.values) / 2.0)
        return {limb: (float(s[2 * i]), float(s[2 * i + 1])) for i, limb in enumerate(LIMBS)}

    def to_dict(self) -> dict[str, Any]:
        return {"kind": self.kind, "values": list(self.values), "sigma": self.sigma}

    @classmethod
    def from_dict(cls, d: Mapping[str, Any]) -> LimbGenome:
        if d.get("kind") != cls.kind:
            raise EncodingError(f"not a walker genome: kind={d.get('kind')!r}")
        return cls(tuple(float(v) for v in d["values"]), float(d.get("sigma", 0.2)))


def hopper_xml(body: dict[str, tuple[float, float]]) -> tuple[str, float]:
    """Hopper-v5's MJCF with the limbs scaled, and the torso's start height."""
    import gymnasium

    path = os.path.join(os.path.dirname(gymnasium.__file__), "envs", "mujoco", "assets",
                        "hopper.xml")
    root = ET.parse(path).getroot()
    h = {limb: HALF[limb] * body[limb][0] for limb in LIMBS}
    r = {limb: RADIUS[limb] * body[limb][1] for limb in LIMBS}
    z0 = h["torso"] + 2 * h["thigh"] + 2 * h["leg"] + ANKLE
    find = {e.get("name"): e for e in root.iter() if e.get("name")}
    find["torso"].set("pos", f"0 0 {z0}")
    for name in ("rootx", "rootz"):
        find[name].set("pos", f"0 0 {-z0}")
    find["rootz"].set("ref", str(z0))
    for limb in LIMBS:
        find[f"{limb}_geom"].set("size", f"{r[limb]} {h[limb]}")
    find["thigh"].set("pos", f"0 0 {-h['torso']}")
    find["thigh_geom"].set("pos", f"0 0 {-h['thigh']}")
    find["leg"].set("pos", f"0 0 {-(2 * h['thigh'] + h['leg'])}")
    find["leg_joint"].set("pos", f"0 0 {h['leg']}")
    toe = 0.13 * body["foot"][0]
    find["foot"].set("pos", f"{toe} 0 {-(h['leg'] + ANKLE)}")
    find["foot_joint"].set("pos", f"{-toe} 0 {ANKLE}")
    find["foot_geom"].set("pos", f"{-toe / 2} 0 {ANKLE}")
    return ET.tostring(root, encoding="unicode"), z0


class WalkerTask(BaseModel):
    """Evolve Hopper bodies (limb lengths and widths) and learn each one's linear policy."""

    model_config = ConfigDict(extra="forbid", frozen=True)
    type: Literal["walker"]
    model: Literal["hopper"] = "hopper"
    t_max: int = Field(default=300, gt=0)
    terminate_when_unhealthy: bool = True


@dataclass(frozen=True)
class LinearSpace:
    """A body's controller: the weights of a linear policy (every body has the same shape)."""

    size: int


class ControlledWalker:
    """A stored walker: its genome and its learned controller."""

    def __init__(self, genome: LimbGenome, controller: tuple[float, ...]) -> None:
        self.genome, self.controller = genome, controller


class WalkerProblem(Problem):
    """Hopper bodies from :class:`LimbGenome`, each one's MJCF built once per process."""

    def __init__(self, task: WalkerTask, direction: str = "maximize") -> None:
        super().__init__(task, direction)  # type: ignore[arg-type]
        from gesp_evo.controllers.linear import MLPPolicy

        self.t_max = self.reeval_t_max = task.t_max
        self.genome_factory = LimbGenome.random
        self._dir = tempfile.mkdtemp(prefix="gesp-walkers-")
        self._envs: dict[str, Any] = {}
        original = self._env(LimbGenome((0.0,) * 8).decode())
        self.policy = MLPPolicy(original.observation_space, original.action_space, ())
        self.space = LinearSpace(self.policy.n_params)
        self.n_params = None  # candidates are bodies (nested runs)

    def _env(self, body: dict[str, tuple[float, float]]) -> Any:
        import gymnasium as gym

        text, z0 = hopper_xml(body)
        key = hashlib.sha256(text.encode()).hexdigest()[:16]
        env = self._envs.get(key)
        if env is None:
            if len(self._envs) >= 8:  # a few bodies' models kept: the current generation's
                self._envs.pop(next(iter(self._envs))).close()
            path = os.path.join(self._dir, f"{key}.xml")
            with open(path, "w") as f:
                f.write(text)
            task = self.task
            env = gym.make("Hopper-v5", xml_file=path, max_episode_steps=self.t_max,
                           healthy_z_range=(0.56 * z0, float("inf")),
                           terminate_when_unhealthy=task.terminate_when_unhealthy,  # type: ignore[union-attr]
                           disable_env_checker=True)
            self._envs[key] = env
        return env

    def decode_body(self, genome: Any) -> Any:
        return genome.decode()

    def controller_space(self, body: Any) -> Any:
        return self.space

    def evaluate_controller(self, body: Any, space: Any, x: Any, stopper: Stopper | None,
                            seed: int, *, keep_curve: bool = True, trace: bool = False,
                            t_max: int | None = None) -> Evaluation:
        inject(seed)  # the platform's test-only fault hook (kill or raise on demand)
        self.policy.set_params(np.asarray(x, dtype=float))
        return rollout(self._env(body), self.policy, stopper, t_max or self.t_max, seed=seed,
                       keep_curve=keep_curve, trace=trace)

    def evaluate(self, candidate: Any, stopper: Stopper | None, seed: int, *,
                 t_max: int | None = None, keep_curve: bool = True,
                 trace: bool = False) -> Evaluation:
        if not isinstance(candidate, ControlledWalker):
            raise TypeError("a walker is evaluated with its learned controller (nested runs)")
        return self.evaluate_controller(candidate.genome.decode(), self.space,
                                        candidate.controller, stopper, seed,
                                        keep_curve=keep_curve, trace=trace, t_max=t_max)

    def picture(self, best: Any, stem: Path, frames: int) -> Path | None:
        """The report's picture of the best walker: a GIF of it walking (MuJoCo's offscreen
        renderer; ``MUJOCO_GL=egl`` where there is no display)."""
        from gesp_evo_extras.gif import walker_gif

        walker = self.from_json(best)
        if not isinstance(walker, ControlledWalker):
            return None  # a genome without its learned controller cannot walk
        return walker_gif(self, walker, stem.with_suffix(".gif"), steps=min(frames, self.t_max))

    def to_json(self, candidate: Any) -> Any:
        if hasattr(candidate, "controller"):  # a stored body: genome and controller
            return {"genome": candidate.genome.to_dict(),
                    "controller": list(candidate.controller)}
        return {"genome": candidate.to_dict()}

    def from_json(self, data: Any) -> Any:
        genome = LimbGenome.from_dict(data["genome"])
        if data.get("controller") is not None:
            return ControlledWalker(genome, tuple(float(v) for v in data["controller"]))
        return genome
