"""A GIF of a walker run's best body driven by its learned controller (MuJoCo's offscreen
renderer: set ``MUJOCO_GL=egl`` on a machine without a display).

    python -m gesp_evo_extras.gif RUN_DIR [--out best_walker.gif] [--steps 300]
"""

from __future__ import annotations

import argparse
import os
from pathlib import Path
from typing import Any

import numpy as np


def best_walker_gif(run_dir: str | Path, out: str | Path, steps: int = 300,
                    size: tuple[int, int] = (320, 240)) -> Path:
    """Write the GIF of ``run_dir``'s best body; returns its path."""
    from gesp_evo.experiment import Store, validate_experiment
    from gesp_evo.experiment.problems import get_problem

    with Store.open(run_dir) as store:
        meta, best = store.meta(), store.best_genome()
    if best is None:
        raise SystemExit(f"{run_dir}: no best body yet")
    cfg = validate_experiment(meta["raw_config"], str(run_dir))
    problem: Any = get_problem(cfg.task, cfg.direction)
    return walker_gif(problem, problem.from_json(best[1]), out, steps, size)


def walker_gif(problem: Any, walker: Any, out: str | Path, steps: int = 300,
               size: tuple[int, int] = (320, 240)) -> Path:
    """Write the GIF of ``walker`` (a body with its controller) walking in ``problem``'s world:
    every second step rendered, up to ``steps`` steps or until the episode ends."""
    import gymnasium as gym
    from PIL import Image

    from gesp_evo_extras.walkers import hopper_xml

    text, z0 = hopper_xml(walker.genome.decode())
    path = Path(out).with_suffix(".xml")
    path.write_text(text)
    env = gym.make("Hopper-v5", xml_file=str(path.resolve()), render_mode="rgb_array",
                   width=size[0], height=size[1], healthy_z_range=(0.56 * z0, float("inf")),
                   disable_env_checker=True)
    problem.policy.set_params(np.asarray(walker.controller, dtype=float))
    obs, _ = env.reset(seed=0)
    frames = []
    for t in range(steps):
        obs, _, terminated, truncated, _ = env.step(problem.policy(obs))
        if t % 2 == 0:
            frames.append(Image.fromarray(env.render()))
        if terminated or truncated:
            break
    env.close()
    path.unlink()
    frames[0].save(out, save_all=True, append_images=frames[1:], duration=40, loop=0)
    return Path(out)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("run_dir")
    ap.add_argument("--out", default="best_walker.gif")
    ap.add_argument("--steps", type=int, default=300)
    args = ap.parse_args()
    os.environ.setdefault("MUJOCO_GL", "egl")
    import gesp_evo_extras  # noqa: F401  (registers the walker task)

    print(f"wrote {best_walker_gif(args.run_dir, args.out, args.steps)}")


if __name__ == "__main__":
    main()
