"""Soak: a long run must hold its memory and its speed flat.

Runs real experiments (learner, GESP, store, checkpoints: ``run_experiment`` as ``gesp-evo
run`` does) for many evaluations in the 2D world and in the arena, each world in its own
process, and records after every generation the evaluations done and the process's resident
memory. Prints, per world, RSS and evaluations per second over the first and the last tenth of
the run (the first generation is left out of the start window: it pays for imports and the
world's build), and the RSS growth per 1000 evaluations between them. Evaluations per second
are given per wall second and per CPU second of this process: on a shared machine only the
second compares the start of a run with its end.

    python benchmarks/soak.py                       # both worlds, the default sizes below
    python benchmarks/soak.py --world arena --evals 5000 --t-max 30

Episodes are kept short on purpose (``--t-max``): a leak grows with evaluations (each one
resets the world and swaps a body or a controller), not with steps, so short episodes find it
sooner. Memory that must grow by design is kept out: CMA-ES rather than NIPES in the arena
(NIPES' novelty archive keeps every descriptor), no curves kept in the store.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

DEFAULTS = {"2d": (20_000, 50), "arena": (5_000, 30)}


def config(world: str, evals: int, t_max: int) -> dict[str, Any]:
    """The soak run of a world: ``evals`` evaluations of ``t_max`` steps under GESP."""
    if world == "2d":
        return {
            "name": "soak_2d", "seed": 0,
            "task": {"type": "modular2d", "terrain": "rough_seed4", "t_max": t_max,
                     "reeval_t_max": t_max, "genome": {"type": "lsystem"}},
            "learner": {"type": "generational", "population": 100, "tournament": 4},
            "stopper": {"type": "gesp", "grace_fraction": 0.2, "rule": "paper"},
            "budget": {"evaluations": evals},
        }
    return {
        "name": "soak_arena", "seed": 0,
        "task": {"type": "arena", "arena": "obstacles", "t_max": t_max, "controller": "elman"},
        "learner": {"type": "cmaes", "sigma0": 1.0, "popsize": 10},
        "stopper": {"type": "gesp", "grace_fraction": 0.2, "rule": "paper"},
        "budget": {"evaluations": evals},
    }


def rss_mb() -> float:
    with open("/proc/self/statm") as f:
        return int(f.read().split()[1]) * os.sysconf("SC_PAGE_SIZE") / 2**20


def soak_one(world: str, evals: int, t_max: int) -> dict[str, Any]:
    """Run one world in this process; returns the figures."""
    from gesp_evo.experiment.config import validate_experiment
    from gesp_evo.experiment.runner import run_experiment
    from gesp_evo.experiment.store import Store

    #: (wall time, evaluations so far, RSS MB, this process's CPU time, steps so far)
    samples: list[tuple[float, int, float, float, int]] = []
    write = Store.write_generation
    count = [0, 0]

    def recording(self: Store, generation: int, rows: Any, *args: Any, **kwargs: Any) -> None:
        write(self, generation, rows, *args, **kwargs)
        count[0] += len(rows)
        count[1] += sum(int(r["evaluation"].steps) for r in rows)
        samples.append((time.perf_counter(), count[0], rss_mb(), time.process_time(), count[1]))

    Store.write_generation = recording  # type: ignore[method-assign]
    data = config(world, evals, t_max)
    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.perf_counter()
        samples.append((t0, 0, rss_mb(), time.process_time(), 0))
        run_experiment(validate_experiment(data, "soak"), data, Path(tmp) / "run",
                       progress=False)
    n = samples[-1][1]
    first = samples[1]  # after the first generation
    tenth = next(s for s in samples if s[1] >= first[1] + n // 10)
    last_start = next(s for s in samples if s[1] >= n - n // 10)
    end = samples[-1]

    def rate(a: tuple[float, ...], b: tuple[float, ...], clock: int = 0) -> float:
        return (b[1] - a[1]) / (b[clock] - a[clock])

    return {
        "world": world, "evaluations": n, "t_max": t_max, "wall_s": end[0] - t0,
        "rss_start_mb": tenth[2], "rss_end_mb": end[2],
        "rss_max_mb": max(s[2] for s in samples),
        "rss_growth_mb_per_1000": 1000 * (end[2] - tenth[2]) / max(1, end[1] - tenth[1]),
        "evals_per_s_start": rate(first, tenth), "evals_per_s_end": rate(last_start, end),
        "evals_per_cpu_s_start": rate(first, tenth, 3),
        "evals_per_cpu_s_end": rate(last_start, end, 3),
        # episodes change length as the learner improves (GESP stops, walls): per step too
        "steps_per_cpu_s_start": (tenth[4] - first[4]) / (tenth[3] - first[3]),
        "steps_per_cpu_s_end": (end[4] - last_start[4]) / (end[3] - last_start[3]),
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--world", choices=["2d", "arena", "both"], default="both")
    ap.add_argument("--evals", type=int, help="evaluations (default 20000 2D, 5000 arena)")
    ap.add_argument("--t-max", type=int, help="steps per episode (default 50 2D, 30 arena)")
    ap.add_argument("--json", action="store_true", help=argparse.SUPPRESS)  # child output
    args = ap.parse_args()
    if args.world != "both" and args.json:
        evals, t_max = DEFAULTS[args.world]
        print(json.dumps(soak_one(args.world, args.evals or evals, args.t_max or t_max)))
        return
    rows = []
    for world in (["2d", "arena"] if args.world == "both" else [args.world]):
        cmd = [sys.executable, __file__, "--world", world, "--json"]
        if args.evals:
            cmd += ["--evals", str(args.evals)]
        if args.t_max:
            cmd += ["--t-max", str(args.t_max)]
        out = subprocess.run(cmd, check=True, capture_output=True, text=True).stdout
        rows.append(json.loads(out.strip().splitlines()[-1]))
    print("| world | evaluations | t_max | wall s | RSS start MB | RSS end MB | MB / 1000 evals "
          "| evals/s start | evals/s end | evals/CPU-s start | evals/CPU-s end "
          "| steps/CPU-s start | steps/CPU-s end |")
    print("|---|---|---|---|---|---|---|---|---|---|---|---|---|")
    for r in rows:
        print(f"| {r['world']} | {r['evaluations']} | {r['t_max']} | {r['wall_s']:.0f} "
              f"| {r['rss_start_mb']:.1f} | {r['rss_end_mb']:.1f} "
              f"| {r['rss_growth_mb_per_1000']:+.2f} | {r['evals_per_s_start']:.1f} "
              f"| {r['evals_per_s_end']:.1f} | {r['evals_per_cpu_s_start']:.1f} "
              f"| {r['evals_per_cpu_s_end']:.1f} | {r['steps_per_cpu_s_start']:.0f} "
              f"| {r['steps_per_cpu_s_end']:.0f} |")


if __name__ == "__main__":
    main()
