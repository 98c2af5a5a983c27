"""Throughput of the 2D world: simulated frames per second per core, by body size.

For each body size (1, 5, 10, 20, 30, 40 modules; random bodies from a seeded numpy Generator,
every module built), it runs ``rollout`` with an empty stopper in test mode (no kill, so every
body runs the full length) and reports frames/s (best of ``--repeats`` identical runs), then
repeats the identical (deterministic) rollout with ``cpSpaceStep`` timed from inside: the share
of the frame spent in the physics engine is inside/total of that same run (median over
repeats), so machine load affects both sides of the ratio alike.

    python benchmarks/modular2d_throughput.py [--frames 2000] [--bodies 3] [--iterations 30]

``--against DIR`` compares this tree with another checkout of the project (e.g. a ``git
worktree`` at an older commit, its extension built): this same script runs in subprocesses on
each tree's code (``--plain``: best-of-repeats frames/s only), interleaved for ``--rounds``
rounds on the same bodies, and it prints per size the median frames/s, microseconds per
module-frame (what grows with the body where the solver does) and the ratio this / other
(interleaving spreads machine noise over both).

``--resets N`` adds the per-evaluation overhead of ``env.reset`` with the ground built once per
env (the default) against rebuilt every reset.

With the compiled servo loop (``_servo.c``) built, each body also runs on the pure-Python loop
right after (bit-identical trajectory, asserted), and the column "vs Python loop" is the
wall-time ratio of the two, measured side by side. ``--python-servo`` makes the Python loop the
one measured. The last column, "vs 1 by 1", is the same body on the compiled loop with its
frames stepped one by one through ``env.step`` against the default (``rollout`` running them in
chunks through ``Modular2DEnv.run_frames``), side by side, same trajectory asserted.

Columns: frames simulated, wall seconds, frames/s, microseconds per frame, of which inside
``cpSpaceStep``, that share, the rest (Python: servo, env, wrappers, rollout loop), and the
share of frames solved with the impact boost.
"""

from __future__ import annotations

import argparse
import math
import os
import subprocess
import sys
import time
from pathlib import Path

import gymnasium as gym
import numpy as np

import gesp_evo.environments  # noqa: F401  (registers the envs)
import gesp_evo.environments.modular2d.env as env_mod
from gesp_evo.environments.modular2d.env import Modular2DEnv
from gesp_evo.environments.modular2d.random_bodies import random_body
from gesp_evo.evaluation import rollout
from gesp_evo.stopping import NeverStop

SIZES = (1, 5, 10, 20, 30, 40)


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


class _TimingOn(NeverStop):
    """An empty stopper that switches the compiled loop's step timer on once the env is reset."""

    def __init__(self, env):
        super().__init__()
        self.env = env

    def begin(self) -> None:
        super().begin()
        servo = self.env.unwrapped._servo
        if servo is not None:
            servo.timing = 1


def _timed_rollout(env, frames: int):
    """One rollout with the physics step timed from inside: by the compiled loop's own clock
    when it runs (it calls cpSpaceStep from C), else by wrapping the env's raw step call."""
    if env.unwrapped.use_compiled and env_mod.COMPILED_LOOP:
        ev = rollout(env, None, _TimingOn(env), frames, keep_curve=False)
        servo = env.unwrapped._servo
        return ev, servo.step_seconds, servo.step_calls
    import gesp_evo.environments.modular2d.servo as servo_mod  # (not in --plain: older trees)

    raw = servo_mod.SPACE_STEP
    timed = _TimedStep(raw)
    servo_mod.SPACE_STEP = timed
    try:
        ev = rollout(env, None, NeverStop(), frames, keep_curve=False)
    finally:
        servo_mod.SPACE_STEP = raw
    return ev, timed.seconds, timed.calls


def _best_wall_with(env, switch: str, frames: int, repeats: int, fitness: float) -> float:
    """Best-of-``repeats`` wall seconds of the same rollout with ``Modular2DEnv.<switch>``
    off (the trajectory asserted bit-identical to the default's ``fitness``)."""
    setattr(Modular2DEnv, switch, False)
    try:
        runs = [rollout(env, None, NeverStop(), frames, keep_curve=False) for _ in range(repeats)]
    finally:
        setattr(Modular2DEnv, switch, True)
    assert all(r.fitness == fitness for r in runs)  # bit-identical trajectory
    return min(r.wall_seconds for r in runs)


def measure(
    body, frames: int, terrain: str, iterations: int | None, direct: bool, repeats: int = 3,
    plain: bool = False,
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
    if plain:  # --plain: frames/s only (what --against compares, on either tree's code)
        return {"bodies": env.unwrapped.body_counts()["n_bodies"], "frames": ev.steps,
                "seconds": wall, "inside": math.nan, "boosted": 0, "python_seconds": math.nan,
                "stepped_seconds": math.nan}
    boost = env.unwrapped._boost
    boosts = boost.count // repeats if boost is not None else 0
    shares = []
    for _ in range(repeats):
        ev2, seconds, calls = _timed_rollout(env, frames)
        assert ev2.steps == ev.steps and ev2.fitness == ev.fitness  # same trajectory
        # inside and total from the same run, so load hits both; the first frame goes through
        # pymunk's public step, which the timer does not see
        shares.append(seconds * ev.steps / max(calls, 1) / ev2.wall_seconds)
    inside = float(np.median(shares)) * wall
    stepped_wall = python_wall = math.nan
    if env.unwrapped.use_compiled and env_mod.COMPILED_LOOP:
        # the same body frame by frame, then on the Python loop
        stepped_wall = _best_wall_with(env, "run_in_chunks", frames, repeats, ev.fitness)
        python_wall = _best_wall_with(env, "use_compiled", frames, repeats, ev.fitness)
    return {
        "bodies": env.unwrapped.body_counts()["n_bodies"],
        "frames": ev.steps,
        "seconds": wall,
        "inside": inside,
        "boosted": boosts,
        "python_seconds": python_wall,
        "stepped_seconds": stepped_wall,
    }


def _rates(tree: Path, args: argparse.Namespace) -> dict[int, float]:
    """frames/s per size from this script run with ``--plain`` on ``tree``'s code (a
    subprocess with ``tree`` first on the path), so both sides measure the same way."""
    cmd = [sys.executable, str(Path(__file__).resolve()), "--plain",
           "--frames", str(args.frames), "--bodies", str(args.bodies), "--seed", str(args.seed),
           "--terrain", args.terrain, "--repeats", str(args.repeats),
           "--sizes", *map(str, args.sizes)]
    if args.iterations:
        cmd += ["--iterations", str(args.iterations)]
    out = subprocess.run(cmd, capture_output=True, text=True, check=True, cwd=tree,
                         env={**os.environ, "PYTHONPATH": str(tree)}).stdout
    rates = {}
    for line in out.splitlines():
        cols = line.split()
        if len(cols) > 4 and cols[0].isdigit() and int(cols[0]) in args.sizes:
            rates[int(cols[0])] = float(cols[3])
    return rates


def compare_trees(args: argparse.Namespace) -> None:
    """This tree against ``--against``, interleaved rounds, median frames/s and the ratio."""
    here, other = Path(__file__).resolve().parents[1], Path(args.against).resolve()
    got: dict[str, list[dict[int, float]]] = {"this": [], "other": []}
    for _ in range(args.rounds):
        got["this"].append(_rates(here, args))
        got["other"].append(_rates(other, args))
    print(f"this tree {here} against {other}: {args.rounds} interleaved rounds, "
          f"{args.bodies} bodies x {args.frames} frames per size, median frames/s and "
          "microseconds per module-frame")
    print(f"{'modules':>7} {'this f/s':>9} {'other f/s':>9} {'this us/mf':>10} "
          f"{'other us/mf':>11} {'this/other':>10}")
    for n in args.sizes:
        a = float(np.median([r[n] for r in got["this"]]))
        b = float(np.median([r[n] for r in got["other"]]))
        print(f"{n:>7} {a:>9.0f} {b:>9.0f} {1e6 / (a * n):>10.2f} {1e6 / (b * n):>11.2f} "
              f"{a / b:>9.2f}x")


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
    ap.add_argument("--python-servo", action="store_true",
                    help="run the pure-Python servo loop instead of the compiled one")
    ap.add_argument("--resets", type=int, default=0,
                    help="also time N resets per body size, ground reused vs rebuilt")
    ap.add_argument("--against", default=None,
                    help="another checkout of the project to compare with, side by side")
    ap.add_argument("--rounds", type=int, default=3, help="--against: interleaved rounds")
    ap.add_argument("--plain", action="store_true",
                    help="frames/s only: no in-step timing, no Python-loop comparison")
    args = ap.parse_args()
    if args.against:
        compare_trees(args)
        return
    Modular2DEnv.use_compiled = not args.python_servo
    rng = np.random.default_rng(args.seed)
    phys = env_mod.PhysicsParams()
    iters = (f"{args.iterations} (fixed)" if args.iterations else
             f"{phys.iterations}-{phys.max_iterations}, {phys.iterations_per_joint:g} per joint"
             + (f", {phys.large_iterations_per_joint:g} from {phys.large_joints} joints"
                if hasattr(phys, "large_joints") else ""))  # --against: older trees have one rate
    print(f"solver iterations {iters}, {args.frames} frames x {args.bodies} bodies per size, "
          f"terrain {args.terrain}, empty stopper, test mode, "
          f"{'direct env' if args.direct else 'gym.make'}, "
          f"{'compiled' if Modular2DEnv.use_compiled and env_mod.COMPILED_LOOP else 'Python'} servo loop")
    head = (f"{'modules':>7} {'frames':>8} {'seconds':>8} {'frames/s':>9} {'us/frame':>9} "
            f"{'us step':>8} {'in step':>8} {'py us':>6} {'boosted':>8} {'vs Python loop':>14} "
            f"{'vs 1 by 1':>9}")
    print(head)
    print("-" * len(head))
    for n in args.sizes:
        rows = [
            measure(random_body(rng, n), args.frames, args.terrain, args.iterations, args.direct,
                    args.repeats, args.plain)
            for _ in range(args.bodies)
        ]
        frames = sum(r["frames"] for r in rows)
        secs = sum(r["seconds"] for r in rows)
        inside = sum(r["inside"] for r in rows)
        boosted = sum(r["boosted"] for r in rows)
        us = 1e6 * secs / frames
        us_in = 1e6 * inside / frames
        slow = sum(r["python_seconds"] for r in rows)
        speedup = "-" if math.isnan(slow) else f"{slow / secs:.2f}x faster"
        stepped = sum(r["stepped_seconds"] for r in rows)
        chunks = "-" if math.isnan(stepped) else f"{stepped / secs:.2f}x"
        print(f"{n:>7} {frames:>8} {secs:>8.3f} {frames / secs:>9.0f} {us:>9.1f} {us_in:>8.1f} "
              f"{inside / secs:>8.1%} {us - us_in:>6.1f} {boosted / frames:>8.1%} {speedup:>14} "
              f"{chunks:>9}")
    if args.resets:
        reset_table(args.sizes, args.resets, args.terrain, args.seed)


def reset_table(sizes: list[int], resets: int, terrain: str, seed: int) -> None:
    """Per-evaluation overhead of ``env.reset`` (space, ground, body, servo loop), in ms, with
    the ground built once per env (the default) and rebuilt every reset, interleaved."""
    print(f"\nenv.reset, ms per reset (best of 3 x {resets} resets, interleaved)")
    print(f"{'modules':>7} {'ground reused':>14} {'rebuilt':>8} {'saved':>6}")
    rng = np.random.default_rng(seed + 1)
    for n in sizes:
        bodies = [random_body(rng, n) for _ in range(5)]
        best = {True: math.inf, False: math.inf}
        for _ in range(3):
            for reuse in (True, False):
                Modular2DEnv.reuse_ground = reuse
                env = Modular2DEnv(bodies[0], terrain)
                t0 = time.perf_counter()
                for k in range(resets):
                    env.set_body(bodies[k % len(bodies)])
                    env.reset()
                best[reuse] = min(best[reuse], (time.perf_counter() - t0) / resets)
        Modular2DEnv.reuse_ground = True
        print(f"{n:>7} {1e3 * best[True]:>14.2f} {1e3 * best[False]:>8.2f} "
              f"{1 - best[True] / best[False]:>6.0%}")


if __name__ == "__main__":
    main()
