"""Terrains for the 2D world: a ground polyline described by a small YAML file.

Four kinds exist (a new terrain needs a YAML file and nothing else; docs/modular2d.md, "Terrain"):

- ``flat``: a level floor.
- ``rough``: the paper's procedural terrain, rebuilt from the algorithm with gym 0.18's seeding
  so it matches the original bit for bit (to 1e-9 against the original's points, shipped as
  ``gesp_evo/data/terrains/terrain_seed4.csv``).
- ``points``: any polyline read from a CSV file (``x,y`` columns, an optional header).
- ``steps``: a flat pad followed by a staircase.

A terrain is plain data (:class:`Terrain`); the builder turns it into pymunk shapes. YAML files
are validated with pydantic models that forbid unknown keys, and every error names the file and
the field. A name (``rough_seed4``) resolves to the package data,
``gesp_evo/data/terrains/<name>.yaml``: the one copy of each shipped terrain, so a source checkout
and an installed package find the same file.
"""

from __future__ import annotations

import hashlib
import math
import struct
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Annotated, Any, Literal, cast

import numpy as np
import yaml
from pydantic import BaseModel, ConfigDict, Field, ValidationError

from gesp_evo.errors import TerrainError

#: The paper's terrain constants (docs/modular2d.md, "Terrain").
TERRAIN_STEP = 14 / 30
TERRAIN_LENGTH = 200
TERRAIN_HEIGHT = 5.0
TERRAIN_STARTPAD = 20
TERRAIN_GRASS = 10
MAX_PERTURBANCE = 24
SCALE = 30.0
GROUND_FRICTION = 2.5


@dataclass(frozen=True, eq=False)
class Terrain:
    """A ground polyline with x non-decreasing (equal x = a vertical riser).

    ``fill_depth`` is how far the solid filling reaches below the surface: pymunk has no
    continuous collision detection, so the ground is built from filled polygons whose top edge is
    the exact surface instead of zero-thickness segments a fast module could pass through.
    """

    points: np.ndarray
    friction: float = GROUND_FRICTION
    fill_depth: float = 1.0
    name: str = "terrain"
    source: str | None = field(default=None, compare=False)

    def __post_init__(self) -> None:
        pts = np.array(self.points, dtype=np.float64)
        check_points(pts, self.name)
        pts.setflags(write=False)
        object.__setattr__(self, "points", pts)
        if not (math.isfinite(self.friction) and self.friction >= 0):
            raise TerrainError(f"{self.name}: friction must be a finite number >= 0")
        if not (math.isfinite(self.fill_depth) and self.fill_depth > 0):
            raise TerrainError(f"{self.name}: fill_depth must be a positive number")

    @property
    def x_range(self) -> tuple[float, float]:
        return float(self.points[0, 0]), float(self.points[-1, 0])

    def height_at(self, x: float) -> float:
        """Surface height at ``x`` (the highest point of a riser); NaN off the ground."""
        xs, ys = self.points[:, 0], self.points[:, 1]
        if x < xs[0] or x > xs[-1]:
            return math.nan
        return float(np.interp(x, xs, ys))

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, Terrain):
            return NotImplemented
        return (
            np.array_equal(self.points, other.points)
            and self.friction == other.friction
            and self.fill_depth == other.fill_depth
        )

    def __hash__(self) -> int:
        return hash((self.points.tobytes(), self.friction, self.fill_depth))


def check_points(pts: np.ndarray, where: str) -> None:
    """Raise TerrainError unless ``pts`` is an (n>=2, 2) finite polyline with x non-decreasing."""
    if pts.ndim != 2 or pts.shape[1] != 2 or pts.shape[0] < 2:
        raise TerrainError(f"{where}: points must be an (n, 2) array with n >= 2, got {pts.shape}")
    if not np.isfinite(pts).all():
        raise TerrainError(f"{where}: points must be finite")
    if (np.diff(pts[:, 0]) < 0).any():
        i = int(np.argmax(np.diff(pts[:, 0]) < 0))
        raise TerrainError(
            f"{where}: x must be non-decreasing (point {i + 1} has x={pts[i + 1, 0]} "
            f"< {pts[i, 0]}); overhangs are not supported"
        )
    if pts[-1, 0] <= pts[0, 0]:
        raise TerrainError(f"{where}: the terrain has zero length")


# -- generators ---------------------------------------------------------------------------------
def gym018_random_state(seed: int) -> np.random.RandomState:
    """A private RandomState seeded the way gym 0.18's ``seeding.np_random(seed)`` did.

    SHA-512 of the decimal seed, first 8 bytes as two little-endian 32-bit words, then
    ``RandomState.seed([w0, w1])`` (a zero high word dropped). The paper's terrain depends on
    exactly this, so it is rebuilt here rather than taken from a newer gym.
    """
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise TerrainError(f"seed must be a non-negative integer, got {seed!r}")
    digest = hashlib.sha512(str(seed).encode("utf8")).digest()[:8]
    w0, w1 = struct.unpack("<II", digest)
    words = [w0, w1] if w1 else [w0]
    rng = np.random.RandomState()
    rng.seed(words)
    return rng


def rough_points(
    seed: int = 4,
    n_points: int = TERRAIN_LENGTH,
    step: float = TERRAIN_STEP,
    height: float = TERRAIN_HEIGHT,
    startpad: int = TERRAIN_STARTPAD,
    grass: int = TERRAIN_GRASS,
    max_perturbance: float = MAX_PERTURBANCE,
) -> np.ndarray:
    """The paper's procedural terrain (the branches of the original generator that actually ran).

    The velocity ``v`` relaxes towards the base height and gets a uniform kick that grows with
    x past the start pad; every ``randint(grass//2, grass)`` points one point repeats the last
    height (the "oneshot"). Returns an (n_points, 2) array.
    """
    rng = gym018_random_state(seed)
    y, v, counter, oneshot = height, 0.0, startpad, False
    pts = np.empty((n_points, 2), dtype=np.float64)
    for i in range(n_points):
        if not oneshot:
            v = 0.5 * v + 0.01 * float(np.sign(height - y))
            if i > startpad:
                lim = max_perturbance * i / n_points
                v += rng.uniform(-lim, lim) / SCALE
            y += v
        oneshot = False
        pts[i] = (i * step, y)
        counter -= 1
        if counter == 0:
            counter = int(rng.randint(grass // 2, grass))
            oneshot = True
    return pts


def flat_points(length: float, height: float = TERRAIN_HEIGHT, start: float = 0.0) -> np.ndarray:
    """A level floor from ``start`` to ``start + length``."""
    return np.array([[start, height], [start + length, height]], dtype=np.float64)


def steps_points(
    height: float = TERRAIN_HEIGHT,
    pad: float = 10.0,
    step_length: float = 1.0,
    step_height: float = 0.1,
    n_steps: int = 20,
    tail: float = 5.0,
) -> np.ndarray:
    """A flat pad from x=0 to ``pad``, then ``n_steps`` treads of ``step_length`` each rising by
    ``step_height`` (negative: going down), then a flat tail. Risers are vertical."""
    pts = [(0.0, height), (pad, height)]
    x, y = pad, height
    for _ in range(n_steps):
        y += step_height
        pts.append((x, y))
        x += step_length
        pts.append((x, y))
    if tail > 0:
        pts.append((x + tail, y))
    return np.array(pts, dtype=np.float64)


def read_points_csv(path: str | Path) -> np.ndarray:
    """Read ``x,y`` points from a CSV. A header row is allowed; with an ``x`` and a ``y``
    column (e.g. ``i,x,y`` as in ``terrain_seed4.csv``) those are used, otherwise the first two columns."""
    p = Path(path)
    if not p.is_file():
        raise TerrainError(f"points file not found: {p}")
    try:
        lines = [ln.strip() for ln in p.read_text().splitlines()]
    except UnicodeDecodeError:
        raise TerrainError(f"{p}: the points file is not UTF-8 text") from None
    lines = [ln for ln in lines if ln and not ln.startswith("#")]
    if not lines:
        raise TerrainError(f"{p}: the points file is empty")
    header = [c.strip().lower() for c in lines[0].split(",")]
    cols = (0, 1)
    body = lines
    try:
        [float(c) for c in header]
    except ValueError:
        body = lines[1:]
        if "x" in header and "y" in header:
            cols = (header.index("x"), header.index("y"))
    rows = []
    for k, ln in enumerate(body, start=2 if body is not lines else 1):
        cells = ln.split(",")
        try:
            rows.append((float(cells[cols[0]]), float(cells[cols[1]])))
        except (ValueError, IndexError):
            raise TerrainError(f"{p}: line {k} is not a pair of numbers: {ln!r}") from None
    pts = np.array(rows, dtype=np.float64).reshape(-1, 2)
    check_points(pts, str(p))
    return pts


# -- YAML schema --------------------------------------------------------------------------------
class _Base(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)
    name: str | None = None
    description: str | None = None
    friction: float = Field(GROUND_FRICTION, ge=0, allow_inf_nan=False)
    fill_depth: float = Field(1.0, gt=0, allow_inf_nan=False)


class FlatTerrainConfig(_Base):
    kind: Literal["flat"]
    height: float = Field(TERRAIN_HEIGHT, allow_inf_nan=False)
    length: float = Field((TERRAIN_LENGTH - 1) * TERRAIN_STEP, gt=0, allow_inf_nan=False)
    start: float = Field(0.0, allow_inf_nan=False)


class RoughTerrainConfig(_Base):
    kind: Literal["rough"]
    seed: int = Field(4, ge=0)
    n_points: int = Field(TERRAIN_LENGTH, ge=2, le=100_000)
    step: float = Field(TERRAIN_STEP, gt=0, allow_inf_nan=False)
    height: float = Field(TERRAIN_HEIGHT, allow_inf_nan=False)
    startpad: int = Field(TERRAIN_STARTPAD, ge=0)
    grass: int = Field(TERRAIN_GRASS, ge=2)
    max_perturbance: float = Field(MAX_PERTURBANCE, ge=0, allow_inf_nan=False)


class PointsTerrainConfig(_Base):
    kind: Literal["points"]
    file: str = Field(description="CSV of x,y points, relative to the YAML file")


class StepsTerrainConfig(_Base):
    kind: Literal["steps"]
    height: float = Field(TERRAIN_HEIGHT, allow_inf_nan=False)
    pad: float = Field(10.0, ge=0, allow_inf_nan=False)
    step_length: float = Field(1.0, gt=0, allow_inf_nan=False)
    step_height: float = Field(0.1, allow_inf_nan=False)
    n_steps: int = Field(20, ge=1, le=10_000)
    tail: float = Field(5.0, ge=0, allow_inf_nan=False)


TerrainModel = FlatTerrainConfig | RoughTerrainConfig | PointsTerrainConfig | StepsTerrainConfig
TerrainConfig = Annotated[TerrainModel, Field(discriminator="kind")]


class _TerrainFile(BaseModel):
    model_config = ConfigDict(extra="forbid")
    terrain: TerrainConfig


def _format_validation(exc: ValidationError, where: str) -> str:
    kinds = {"flat", "rough", "points", "steps"}
    parts = []
    for err in exc.errors():
        loc = [str(x) for x in err["loc"][1:]]  # drop the wrapper's "terrain"
        if loc and loc[0] in kinds:
            loc = loc[1:]  # drop the discriminator's tag
        fld = ".".join(loc) if loc else "kind"
        parts.append(f"field {fld!r}: {err['msg']}")
    return f"{where}: invalid terrain: " + "; ".join(parts)


def terrain_from_config(
    cfg: dict[str, Any] | BaseModel, *, base_dir: Path | None = None, where: str = "terrain"
) -> Terrain:
    """Build a :class:`Terrain` from a parsed config mapping (or a validated model)."""
    model: TerrainModel
    if isinstance(cfg, BaseModel):
        model = cast(TerrainModel, cfg)
    else:
        if not isinstance(cfg, dict):
            raise TerrainError(f"{where}: a terrain must be a mapping, got {type(cfg).__name__}")
        if "kind" not in cfg:
            raise TerrainError(
                f"{where}: field 'kind' is missing (one of flat, rough, points, steps)"
            )
        try:
            model = _TerrainFile.model_validate({"terrain": cfg}).terrain
        except ValidationError as exc:
            raise TerrainError(_format_validation(exc, where)) from None
    name = model.name or where
    common: dict[str, Any] = {"friction": model.friction, "fill_depth": model.fill_depth, "name": name}
    if isinstance(model, FlatTerrainConfig):
        pts = flat_points(model.length, model.height, model.start)
    elif isinstance(model, RoughTerrainConfig):
        pts = rough_points(
            model.seed, model.n_points, model.step, model.height, model.startpad, model.grass,
            model.max_perturbance,
        )
    elif isinstance(model, StepsTerrainConfig):
        pts = steps_points(
            model.height, model.pad, model.step_length, model.step_height, model.n_steps,
            model.tail,
        )
    else:
        file = Path(model.file)
        if not file.is_absolute():
            file = (base_dir or Path.cwd()) / file
        try:
            pts = read_points_csv(file)
        except TerrainError as exc:
            raise TerrainError(f"{where}: field 'file': {exc}") from None
    return Terrain(pts, source=where, **common)


# -- lookup -------------------------------------------------------------------------------------
def _packaged_dir() -> Path:
    return Path(str(resources.files("gesp_evo").joinpath("data", "terrains")))


def terrain_dirs() -> list[Path]:
    """Folders searched for terrain names: the package data (``gesp_evo/data/terrains``)."""
    return [d for d in (_packaged_dir(),) if d.is_dir()]


def available_terrains() -> list[str]:
    """Names of the terrains that ship with the project."""
    names: set[str] = set()
    for d in terrain_dirs():
        names.update(p.stem for p in d.glob("*.yaml"))
    return sorted(names)


def resolve_terrain_path(name_or_path: str | Path) -> Path:
    """A YAML path for a terrain name (``rough_seed4``) or an existing file path."""
    p = Path(name_or_path)
    if p.suffix in (".yaml", ".yml") or p.is_file() or len(p.parts) > 1:
        if p.is_file():
            return p
        raise TerrainError(f"terrain file not found: {p}")
    for d in terrain_dirs():
        for ext in (".yaml", ".yml"):
            cand = d / f"{p.name}{ext}"
            if cand.is_file():
                return cand
    raise TerrainError(
        f"unknown terrain {str(name_or_path)!r}; known: {', '.join(available_terrains())} "
        "(or give a path to a YAML file)"
    )


def load_terrain_file(path: str | Path) -> Terrain:
    """Read and validate one terrain YAML file (the keys of a terrain config at top level)."""
    p = Path(path)
    try:
        data = yaml.safe_load(p.read_text())
    except OSError as exc:
        raise TerrainError(f"cannot read terrain file {p}: {exc}") from None
    except UnicodeDecodeError:
        raise TerrainError(f"{p}: the terrain file is not UTF-8 text") from None
    except yaml.YAMLError as exc:
        raise TerrainError(f"{p}: not valid YAML: {exc}") from None
    if not isinstance(data, dict):
        raise TerrainError(f"{p}: a terrain file must be a mapping of fields")
    data.setdefault("name", p.stem)
    return terrain_from_config(data, base_dir=p.parent, where=str(p))


_CACHE: dict[tuple[str, float], Terrain] = {}


def load_terrain(terrain: str | Path | Terrain | dict[str, Any]) -> Terrain:
    """Accept a :class:`Terrain`, a config mapping, a terrain name or a YAML path.

    Files are cached by resolved path and modification time, since every ``reset`` may ask.
    """
    if isinstance(terrain, Terrain):
        return terrain
    if isinstance(terrain, dict):
        return terrain_from_config(terrain)
    if not isinstance(terrain, str | Path):
        raise TerrainError(
            f"terrain must be a name, a path, a mapping or a Terrain, got {type(terrain).__name__}"
        )
    path = resolve_terrain_path(terrain).resolve()
    key = (str(path), path.stat().st_mtime)
    hit = _CACHE.get(key)
    if hit is None:
        hit = _CACHE[key] = load_terrain_file(path)
    return hit
