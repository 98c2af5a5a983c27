"""Throughput of the exploration arena: simulated seconds per wall second on one core.

For the default robot in every shipped arena, runs random Elman controllers (171 parameters
drawn from a seeded Generator, U[-1, 1] + N(0, 1) like NIPES' first samples) through
``gesp_evo.evaluation.rollout`` for full 30 s episodes, and times the calls to Bullet's
``stepSimulation`` separately to show where the time goes. Prints one table row per arena.

    python benchmarks/arena_throughput.py [--evals 10] [--physics-dt 0.005] [--iterations 10]

Target: one 30 s evaluation costs at most 0.3 s of wall time on one core. Wall numbers on a
shared machine are noisy (other processes take the core); the CPU-seconds column counts this
process only. Compare settings side by side in one run (``--compare`` runs 0.005/0.01 s x 10/50
solver iterations arena by arena). "in stepSim" is the share of wall time spent inside Bullet's
``stepSimulation``; the rest is ray casts, the controller, the env and the rollout loop.
"""

from __future__ import annotations

import argparse
import os
import time

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import numpy as np  # noqa: E402

from gesp_evo.controllers.elman import Elman, elman_n_params  # noqa: E402
from gesp_evo.environments.arena.env import ExploreArenaEnv  # noqa: E402
from gesp_evo.environments.arena.spec import shipped_arenas  # noqa: E402
from gesp_evo.evaluation import rollout  # noqa: E402


class _Timed:
    """Wraps a zero-argument callable and accumulates its wall time."""

    def __init__(self, fn):
        self.fn = fn
        self.seconds = 0.0
        self.calls = 0

    def __call__(self):
        t0 = time.perf_counter()
        self.fn()
        self.seconds += time.perf_counter() - t0
        self.calls += 1


def measure(arena: str, evals: int, seed: int, physics_dt: float | None,
            iterations: int | None) -> dict[str, float]:
    env = ExploreArenaEnv(arena, physics_dt=physics_dt)
    if iterations is not None:
        env.bullet_client.setPhysicsEngineParameter(numSolverIterations=iterations)
    timed = _Timed(env._step_sim)
    env._step_sim = timed
    rng = np.random.default_rng(seed)
    n = elman_n_params()
    wall = sim = cpu = 0.0
    fitness = []
    for _ in range(evals):
        theta = rng.uniform(-1, 1, n) + rng.normal(0, 1, n)
        c0 = time.process_time()
        ev = rollout(env, Elman(theta), None, env.max_steps)
        cpu += time.process_time() - c0
        wall += ev.wall_seconds
        sim += ev.steps * env.dt
        fitness.append(ev.fitness)
    env.close()
    return {"wall": wall, "sim": sim, "step_share": timed.seconds / wall, "evals": evals,
            "per_eval": wall / evals, "cpu_per_eval": cpu / evals, "mean_f": float(np.mean(fitness)),
            "cells": float(np.mean(fitness)) * env.arena.cells}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--evals", type=int, default=10)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--physics-dt", type=float, default=None)
    ap.add_argument("--iterations", type=int, default=None)
    ap.add_argument("--compare", action="store_true",
                    help="interleave physics_dt 0.005/0.01 x solver iterations 10/50")
    args = ap.parse_args()
    settings = [(args.physics_dt, args.iterations)]
    if args.compare:
        settings = [(0.005, 10), (0.005, 50), (0.01, 10), (0.01, 50)]
    print(f"{'arena':<11} {'dt':>6} {'iters':>5} {'evals':>5} {'sim s/wall s':>12} "
          f"{'wall s/eval':>11} {'cpu s/eval':>10} {'in stepSim':>10} {'mean cells':>10}")
    for arena in shipped_arenas():
        for dt, it in settings:
            r = measure(arena, args.evals, args.seed, dt, it)
            print(f"{arena:<11} {dt or 'yaml':>6} {it or 'yaml':>5} {r['evals']:>5} "
                  f"{r['sim'] / r['wall']:>12.1f} {r['per_eval']:>11.3f} "
                  f"{r['cpu_per_eval']:>10.3f} {100 * r['step_share']:>9.1f}% "
                  f"{r['cells']:>10.2f}")


if __name__ == "__main__":
    main()
