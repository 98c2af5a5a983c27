"""Memory over many body swaps: one arena env, 1,000 evolved bodies, RSS start and end.

A nested run drives every body of a worker through one ``ExploreArenaEnv``
(``ArenaProblem.evaluate_controller`` calls ``env.set_robot``). This feeds the env 1,000 wheeled
bodies (random genomes and chains of mutants, seeded), runs one short episode of a random Elman
controller sized by each, and prints the process's resident set size (``VmRSS``) along the way.
PyBullet cannot free collision shapes that a removed body used, so the env resets the physics
server on every swap; this measures that the reset keeps memory flat.

    python benchmarks/arena_body_swaps.py [--bodies 1000] [--steps 20] [--arena obstacles]
"""

from __future__ import annotations

import argparse
import os
import time

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import numpy as np  # noqa: E402

from gesp_evo.controllers.elman import Elman, elman_n_params  # noqa: E402
from gesp_evo.encodings.wheeled import WheeledGenome  # noqa: E402
from gesp_evo.environments.arena.env import ExploreArenaEnv  # noqa: E402
from gesp_evo.evaluation import rollout  # noqa: E402


def rss_mb() -> float:
    """Resident set size of this process (MB), from /proc."""
    with open("/proc/self/status") as f:
        for line in f:
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) / 1024
    raise RuntimeError("no VmRSS in /proc/self/status")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--bodies", type=int, default=1000)
    ap.add_argument("--steps", type=int, default=20, help="control steps per episode")
    ap.add_argument("--arena", default="obstacles")
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args()
    rng = np.random.Generator(np.random.PCG64(np.random.SeedSequence(args.seed)))
    env = ExploreArenaEnv(args.arena, solver_iterations=50)
    g = WheeledGenome.random(rng)
    marks = sorted({1, 10, 100, args.bodies // 2, args.bodies})
    rows = []
    t0 = time.perf_counter()
    start = None
    for i in range(1, args.bodies + 1):
        g = WheeledGenome.random(rng) if i % 4 == 1 else g.mutate(rng)
        body = g.decode()
        env.set_robot(body)
        theta = rng.normal(0.0, 1.0, elman_n_params(body.n_sensors, 8, body.n_wheels))
        rollout(env, Elman(theta, n_in=body.n_sensors, n_out=body.n_wheels), None, args.steps)
        if i == 1:
            start = rss_mb()
        if i in marks:
            rows.append((i, rss_mb(), time.perf_counter() - t0))
    env.close()
    print(f"\n## RSS over {args.bodies} body swaps ({args.arena}, {args.steps}-step episodes)\n")
    print("| bodies | RSS (MB) | wall (s) |")
    print("|---|---|---|")
    for i, rss, wall in rows:
        print(f"| {i} | {rss:.1f} | {wall:.1f} |")
    assert start is not None
    print(f"\nRSS start (after body 1) {start:.1f} MB, end {rows[-1][1]:.1f} MB: "
          f"{rows[-1][1] - start:+.1f} MB over {args.bodies - 1} swaps")


if __name__ == "__main__":
    main()
