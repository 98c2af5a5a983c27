"""What the arena's rebuilding ``reset`` costs against respawning the robot alone.

``ExploreArenaEnv.reset`` resets the physics server and builds the world and the robot again,
so an episode depends on nothing that ran before it (gesp_evo/environments/arena/env.py).
Respawning the robot alone was cheaper but let a controller's episode depend on the episodes
before it. This times both, interleaved episode by episode in one process (the same random
Elman controllers, full episodes of the chosen arena), and prints CPU seconds per episode and
per simulated step, the ratio of the two, and the reset's own share:

    python benchmarks/arena_reset.py [--arena obstacles] [--episodes 40]
"""

from __future__ import annotations

import argparse
import os
import time

os.environ.setdefault("OMP_NUM_THREADS", "1")

import numpy as np  # noqa: E402

from gesp_evo.controllers.elman import Elman, elman_n_params  # noqa: E402
from gesp_evo.environments.arena.env import ExploreArenaEnv  # noqa: E402
from gesp_evo.evaluation import rollout  # noqa: E402


class RespawnOnly(ExploreArenaEnv):
    """The earlier reset: the world stays, the robot is removed and spawned again."""

    def reset(self, *, seed=None, options=None):  # type: ignore[no-untyped-def]
        p = self._p
        rebuild, reset_sim = self._build, p.resetSimulation
        try:  # the parent's reset, with its server reset and rebuild replaced by a respawn
            p.resetSimulation = lambda: None
            self._build = lambda client, pose=None: self._respawn(pose)  # type: ignore[method-assign]
            return super().reset(seed=seed, options=options)
        finally:
            p.resetSimulation, self._build = reset_sim, rebuild  # type: ignore[method-assign]

    def _respawn(self, pose: tuple[float, float, float] | None) -> None:
        s = self.arena.start
        self._p.removeBody(self._body)
        self._body = self._builder.spawn(pose if pose is not None else (s.x, s.y, s.yaw))
        self._sensors.body = self._body


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--arena", default="obstacles")
    ap.add_argument("--episodes", type=int, default=40)
    args = ap.parse_args()
    envs = {"rebuild (now)": ExploreArenaEnv(args.arena), "respawn only": RespawnOnly(args.arena)}
    rng = np.random.default_rng(0)
    n = elman_n_params(2, 8, 4, True)
    cpu = dict.fromkeys(envs, 0.0)
    in_reset = dict.fromkeys(envs, 0.0)
    steps = dict.fromkeys(envs, 0)
    for name, env in envs.items():  # time the reset inside each rollout
        def timed(*a, _reset=env.reset, _name=name, **kw):  # type: ignore[no-untyped-def]
            t0 = time.process_time()
            try:
                return _reset(*a, **kw)
            finally:
                in_reset[_name] += time.process_time() - t0
        env.reset = timed  # type: ignore[method-assign]
    for _ in range(args.episodes):
        theta = rng.uniform(-1, 1, n) + rng.normal(0, 1, n)
        for name, env in envs.items():  # interleaved: the machine's noise falls on both
            t0 = time.process_time()
            ev = rollout(env, Elman(theta), None, env.max_steps)
            cpu[name] += time.process_time() - t0
            steps[name] += int(ev.steps)
    print(f"{args.arena}: {args.episodes} full episodes each, interleaved, CPU time of this process")
    print(f"{'reset':14} {'CPU s/episode':>14} {'us/step':>9} {'of it in reset()':>17}")
    for name in envs:
        total = cpu[name]
        print(f"{name:14} {total / args.episodes:14.4f} {1e6 * total / steps[name]:9.1f} "
              f"{in_reset[name] / total:17.1%}")
    now, old = (cpu[k] for k in envs)
    print(f"ratio rebuild / respawn: {now / old:.3f}")
    for env in envs.values():
        env.close()


if __name__ == "__main__":
    main()
