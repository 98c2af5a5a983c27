"""What ``gesp-evo replay`` and ``gesp-evo arena show`` do: pictures of bodies and arenas."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from gesp_evo.errors import ConfigError, StoreError
from gesp_evo.experiment.store import DB_NAME, Store


def _body_from(source: str | Path) -> tuple[Any, str | None]:
    """A BodySpec from a body/genome JSON file or a run's best genome, and the run's terrain."""
    from gesp_evo.encodings import genome_from_dict
    from gesp_evo.environments.modular2d.body import BodySpec

    p = Path(source)
    if p.is_dir() or p.name == DB_NAME or p.suffix == ".db":
        with Store.open(p) as store:
            meta = store.meta()
            best = store.best_genome()
        task = meta.get("config", {}).get("task", {})
        if task.get("type") != "modular2d":
            raise StoreError(f"{p}: replay draws 2D creatures; this run's task is "
                             f"{task.get('type')!r}")
        if best is None or "genome" not in best[1]:
            raise StoreError(f"{p}: the run has no eligible best genome yet")
        return _decoded(best[1]), task.get("terrain")
    data = _json_file(p, "replay source", "a run directory, a genome or a body JSON")
    if isinstance(data, dict) and "kind" in data:
        return genome_from_dict(data).decode(), None
    if isinstance(data, dict) and "genome" in data:
        return _decoded(data), None
    return BodySpec.from_dict(data), None


def _default_terrain() -> str:
    """The 2D task's terrain when neither the command nor the source names one (the schema's)."""
    from gesp_evo.experiment.config import Modular2DTask

    return str(Modular2DTask.model_fields["terrain"].default)


def replay(source: str | Path, out: str | Path, *, terrain: str | None = None,
           frames: int = 1000, fps: int = 25, snapshot: str | None = None,
           every: int = 2) -> list[Path]:
    """Write a GIF/MP4 (and optionally a PNG snapshot) of a body's no-stopping rollout of
    ``frames`` frames, keeping every ``every``-th (2 at 25 frames/s: real time)."""
    from gesp_evo.experiment.video import save_replay, save_snapshot

    if frames < 1:
        raise ConfigError(f"--frames must be >= 1, got {frames}")
    body, run_terrain = _body_from(source)
    terrain = terrain or run_terrain or _default_terrain()
    try:
        written = [save_replay(body, terrain, out, frames=frames, fps=fps, every=every)]
        if snapshot:
            written.append(save_snapshot(body, terrain, snapshot, frame=frames))
    except (ValueError, RuntimeError) as exc:
        raise ConfigError(str(exc)) from None
    return written


def show_arena(file: str | Path, out: str | Path | None = None) -> Path:
    """Render an arena YAML file top-down to PNG (default: ``<name>.png`` in the working directory)."""
    from gesp_evo.environments.arena.render import render_arena_png

    target = Path(out) if out else Path(file).with_suffix(".png").name
    return Path(render_arena_png(file, target))


def show_body(arena: str | Path, source: str | Path, out: str | Path | None = None) -> Path:
    """Draw a wheeled body beside ``arena`` (``gesp-evo arena show ARENA --body SOURCE``).

    ``source`` is a wheeled genome JSON, a stored body (``{"genome": ..., "controller": ...}``)
    or an arena nested run (its best body). With a learned controller the body's no-stopping
    episode in ``arena`` is run too, and its visited cells and path are drawn. Everything is
    read and checked before anything is written.
    """
    import numpy as np

    from gesp_evo.controllers.elman import Elman
    from gesp_evo.encodings import genome_from_dict
    from gesp_evo.environments.arena.body_render import render_body_png
    from gesp_evo.environments.arena.env import ExploreArenaEnv
    from gesp_evo.environments.arena.spec import load_arena

    p = Path(source)
    task: dict[str, Any] = {}
    if p.is_dir() or p.name == DB_NAME or p.suffix == ".db":
        with Store.open(p) as store:
            task = store.meta().get("config", {}).get("task", {})
            best = store.best_genome()
        if task.get("type") != "arena" or not task.get("genome"):
            raise StoreError(f"{p}: not a nested arena run (task {task.get('type')!r})")
        if best is None:
            raise StoreError(f"{p}: the run has no eligible best body yet")
        data: Any = best[1]
    else:
        data = _json_file(p, "body file", "a genome JSON or a run directory")
        if not isinstance(data, dict):
            raise StoreError(f"{p}: expected a JSON object (a wheeled genome or a stored body)")
        if "kind" in data:
            data = {"genome": data}
    genome = genome_from_dict(data.get("genome") or {})
    if getattr(genome, "task", None) != "arena":
        raise StoreError(f"{p}: a {genome.kind!r} genome is not an arena body (use wheeled)")
    robot = genome.decode()
    spec = load_arena(arena)
    visited = trajectory = None
    controller = data.get("controller")
    if controller is not None:
        kwargs = dict(task.get("env_kwargs") or {})
        env = ExploreArenaEnv(spec, robot=robot, **kwargs)
        try:
            policy = Elman(np.asarray(controller, dtype=float), n_in=robot.n_sensors,
                           n_out=robot.n_wheels, recurrent=task.get("controller", "elman") == "elman")
            obs, info = env.reset()
            policy.reset()
            path = [info["position"]]
            for _ in range(int(task.get("t_max") or env.max_steps)):
                obs, _r, term, trunc, info = env.step(policy(obs))
                path.append(info["position"])
                if term or trunc:
                    break
            visited, trajectory = info["descriptor"], np.asarray(path)
        finally:
            env.close()
    target = Path(out) if out else Path(f"{spec.name}_body.png")
    return Path(render_body_png(robot, target, arena=spec, visited=visited,
                                trajectory=trajectory))


def _json_file(p: Path, what: str, expected: str) -> Any:
    """The JSON in file ``p`` (``what`` names it when it is missing, ``expected`` says what it
    should have been when it is not text); a one-line ``StoreError`` otherwise."""
    if not p.is_file():
        raise StoreError(f"{what} not found: {p}")
    try:
        return json.loads(p.read_text())
    except json.JSONDecodeError as exc:
        raise StoreError(f"{p}: not valid JSON ({exc.msg}, line {exc.lineno})") from None
    except UnicodeDecodeError:
        raise StoreError(f"{p}: not UTF-8 text ({expected})") from None


def _decoded(data: dict) -> object:
    """The body a stored candidate drives: a genome, or a nested run's body with its learned
    controller."""
    from gesp_evo.encodings import genome_from_dict
    from gesp_evo.experiment.problems import ControlledBody

    genome = genome_from_dict(data["genome"])
    if data.get("controller") is not None:
        return ControlledBody(genome, tuple(float(v) for v in data["controller"])).decode()
    return genome.decode()
