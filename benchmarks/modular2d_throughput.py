"""Throughput of the 2D world: simulated frames per second per core, by body size.

For each body size (1, 5, 10, 20, 40 modules; random bodies from a seeded numpy Generator,
every module built), it runs ``rollout`` with an empty stopper in test mode (no kill, so every
body runs the full length) and reports frames/s (best of ``--repeats`` identical runs), then
repeats the identical (deterministic) rollout with ``cpSpaceStep`` timed from inside: the share
of the frame spent in the physics engine is inside/total of that same run (median over
repeats), so machine load affects both sides of the ratio alike.

    python benchmarks/modular2d_throughput.py [--frames 2000] [--bodies 3] [--iterations 30]

Columns: frames simulated, wall seconds, frames/s, microseconds per frame, of which inside
``cpSpaceStep``, that share, the rest (Python: servo, env, wrappers, rollout loop), and the
share of frames solved with the impact boost.
"""

from __future__ import annotations

import argparse
import time

import gymnasium as gym
import numpy as np

import gesp_evo  # noqa: F401  (registers the envs)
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


def measure(
    body, frames: int, terrain: str, iterations: int | None, direct: bool, repeats: int = 3
) -> dict[str, float]:
    kw = {"mode": "test", "t_max": frames, "iterations": iterations}
    if direct:
        env = Modular2DEnv(body, terrain, **kw)
    else:  # as experiments build it, with gymnasium's default wrappers
        env = gym.make("gesp_evo/Modular2D-v0", body=body, terrain=terrain, **kw)
    # best of `repeats` identical rollouts: the least disturbed by other processes
    runs = [rollout(env, None, NeverStop(), frames, keep_curve=False) for _ in range(repeats)]
    ev = runs[0]
    wall = min(r.wall_seconds for r in runs)
    boost = env.unwrapped._boost
    boosts = boost.count // repeats if boost is not None else 0
    raw = env_mod._SPACE_STEP
    shares = []
    for _ in range(repeats):
        timed = _TimedStep(raw)
        env_mod._SPACE_STEP = timed
        try:
            ev2 = rollout(env, None, NeverStop(), frames, keep_curve=False)
        finally:
            env_mod._SPACE_STEP = raw
        assert ev2.steps == ev.steps and ev2.fitness == ev.fitness  # same trajectory
        # inside and total from the same run, so load hits both; the first frame goes through
        # pymunk's public step, which the wrapper does not see
        shares.append(timed.seconds * ev.steps / max(timed.calls, 1) / ev2.wall_seconds)
    inside = float(np.median(shares)) * wall
    return {
        "bodies": env.unwrapped.body_counts()["n_bodies"],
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
    ap.add_argument("--direct", action="store_true", help="skip gym.make's wrappers")
    ap.add_argument("--repeats", type=int, default=3, help="best-of repeats per body")
    args = ap.parse_args()
    rng = np.random.default_rng(args.seed)
    iters = args.iterations or env_mod.PhysicsParams().iterations
    print(f"solver iterations {iters}, {args.frames} frames x {args.bodies} bodies per size, "
          f"terrain {args.terrain}, empty stopper, test mode, "
          f"{'direct env' if args.direct else 'gym.make'}")
    head = (f"{'modules':>7} {'frames':>8} {'seconds':>8} {'frames/s':>9} {'us/frame':>9} "
            f"{'us step':>8} {'in step':>8} {'py us':>6} {'boosted':>8}")
    print(head)
    print("-" * len(head))
    for n in args.sizes:
        rows = [
            measure(random_body(rng, n), args.frames, args.terrain, args.iterations, args.direct,
                    args.repeats)
            for _ in range(args.bodies)
        ]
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
