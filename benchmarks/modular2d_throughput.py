"""Throughput of the 2D world: simulated frames per second per core, by body size.

For each body size (1, 5, 10, 20, 40 modules; random bodies from a seeded numpy Generator,
every module built), it runs ``rollout`` with an empty stopper in test mode (no kill, so every
body runs the full length) and reports frames/s, then repeats the identical (deterministic)
rollout with ``cpSpaceStep`` timed from inside to get the share of the frame spent in the
physics engine. The two runs are side by side in one process, so machine load affects both.

    python benchmarks/modular2d_throughput.py [--frames 2000] [--bodies 3] [--iterations 30]
"""

from __future__ import annotations

import argparse
import time

import numpy as np

import gesp_evo.environments.modular2d.env as env_mod
from gesp_evo.environments.modular2d.env import Modular2DEnv
from gesp_evo.environments.modular2d.random_bodies import random_body
from gesp_evo.evaluation import rollout
from gesp_evo.stopping import NeverStop

SIZES = (1, 5, 10, 20, 40)


class _TimedStep:
    """Wraps the env's raw space-step call and accumulates the time spent inside it."""

    def __init__(self, inner):
        self.inner = inner
        self.seconds = 0.0
        self.calls = 0

    def __call__(self, space, dt):
        t0 = time.perf_counter()
        self.inner(space, dt)
        self.seconds += time.perf_counter() - t0
        self.calls += 1


def measure(body, frames: int, terrain: str, iterations: int | None) -> dict[str, float]:
    env = Modular2DEnv(body, terrain, mode="test", t_max=frames, iterations=iterations)
    ev = rollout(env, None, NeverStop(), frames, keep_curve=False)
    wall = ev.wall_seconds
    boosts = env._boost.count if env._boost is not None else 0
    raw = env_mod._SPACE_STEP
    timed = _TimedStep(raw)
    env_mod._SPACE_STEP = timed
    try:
        ev2 = rollout(env, None, NeverStop(), frames, keep_curve=False)
    finally:
        env_mod._SPACE_STEP = raw
    assert ev2.steps == ev.steps and ev2.fitness == ev.fitness  # same trajectory
    # the first frame goes through pymunk's public step, which the wrapper does not see
    inside = timed.seconds * ev.steps / max(timed.calls, 1)
    return {
        "bodies": env.body_counts()["n_bodies"],
        "frames": ev.steps,
        "seconds": wall,
        "inside": inside,
        "boosted": boosts,
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--frames", type=int, default=2000, help="frames per rollout")
    ap.add_argument("--bodies", type=int, default=3, help="random bodies per size")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--terrain", default="rough_seed4")
    ap.add_argument("--iterations", type=int, default=None, help="solver iterations")
    ap.add_argument("--sizes", type=int, nargs="*", default=list(SIZES))
    args = ap.parse_args()
    rng = np.random.default_rng(args.seed)
    iters = args.iterations or env_mod.PhysicsParams().iterations
    print(f"solver iterations {iters}, {args.frames} frames x {args.bodies} bodies per size, "
          f"terrain {args.terrain}, empty stopper, test mode")
    head = (f"{'modules':>7} {'frames':>8} {'seconds':>8} {'frames/s':>9} {'us/frame':>9} "
            f"{'us step':>8} {'in step':>8} {'py us':>6} {'boosted':>8}")
    print(head)
    print("-" * len(head))
    for n in args.sizes:
        rows = [measure(random_body(rng, n), args.frames, args.terrain, args.iterations)
                for _ in range(args.bodies)]
        frames = sum(r["frames"] for r in rows)
        secs = sum(r["seconds"] for r in rows)
        inside = sum(r["inside"] for r in rows)
        boosted = sum(r["boosted"] for r in rows)
        us = 1e6 * secs / frames
        us_in = 1e6 * inside / frames
        print(f"{n:>7} {frames:>8} {secs:>8.3f} {frames / secs:>9.0f} {us:>9.1f} {us_in:>8.1f} "
              f"{inside / secs:>8.1%} {us - us_in:>6.1f} {boosted / frames:>8.1%}")


if __name__ == "__main__":
    main()
