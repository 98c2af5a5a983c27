"""Where a run's wall time goes: physics step, env reset/build, stopper, learner, store, rest.

For a Standard and a GESP run of each world (2D L-System, arena with NIPES; serial, the shipped
configs with ``stopper_sync: 1``) this times every part by wrapping the methods that do it
(``env.step``, ``env.reset``/``set_body``, genome ``decode``, the learner's ``ask``/``tell``,
``Store.write_generation``, the stopper's ``frozen``/``end``; ``report`` is counted per call and
costed by a micro-benchmark in the same run, since wrapping it would cost more than it does).
Then it compares wall-clock evaluations per second GESP / Standard with the frames-per-
evaluation ratio Standard / GESP (1.0 means the frame savings show up in seconds in full) and
splits that into what the simulated bodies cost per frame and what the run adds around each
evaluation. At an equal frame budget the two 2D runs simulate different bodies (GESP's has
evolved for more generations), so it also runs both 2D configs' first generation alone, where
the bodies are the same (``--same-bodies``). Last, it measures one GESP run on 1 worker
against 2 process and 2 Ray workers with the speculative sequential mode (same store), with
the speculative share of simulated steps.

    python benchmarks/run_overhead.py [--frames 300000] [--arena-steps 15000] [--repeats 2]
                                      [--same-bodies 200] [--worker-rounds 3]
                                      [--no-parallel | --only-workers]

The wrappers add about half a microsecond per call, charged to the wrapped part.
"""

from __future__ import annotations

import argparse
import functools
import json
import shutil
import sqlite3
import statistics
import tempfile
import time
from collections import defaultdict
from pathlib import Path
from typing import Any

from gesp_evo.experiment.config import load_experiment
from gesp_evo.experiment.runner import run_experiment
from gesp_evo.stopping import GESP

ROOT = Path(__file__).resolve().parents[1]
WORLDS = {
    "2D L-System": ("configs/modular2d/lsystem_standard.yaml", "configs/modular2d/lsystem_gesp_paper.yaml",
                    "frames"),
    "arena NIPES": ("configs/arena/obstacles_nipes_standard.yaml",
                    "configs/arena/obstacles_nipes_gesp.yaml", "arena"),
}


class Timers:
    """Accumulated seconds and calls per part, from wrapped methods."""

    def __init__(self) -> None:
        self.seconds: dict[str, float] = defaultdict(float)
        self.calls: dict[str, int] = defaultdict(int)
        self._undo: list[tuple[Any, str, Any]] = []

    def wrap(self, owner: Any, name: str, part: str) -> None:
        original = owner.__dict__[name]
        seconds, calls = self.seconds, self.calls

        @functools.wraps(original)
        def timed(*args: Any, **kwargs: Any) -> Any:
            t0 = time.perf_counter()
            try:
                return original(*args, **kwargs)
            finally:
                seconds[part] += time.perf_counter() - t0
                calls[part] += 1

        setattr(owner, name, timed)
        self._undo.append((owner, name, original))

    def restore(self) -> None:
        for owner, name, original in reversed(self._undo):
            setattr(owner, name, original)
        self._undo.clear()


def report_cost_ns(reps: int = 200_000) -> float:
    """GESP.report per call on a full reference (the paper rule), in this process now."""
    g = GESP(4800, 130, rule="paper")
    import numpy as np

    from gesp_evo.evaluation import Evaluation

    g.end(Evaluation(10.0, 4800, "completed", curve=np.linspace(0, 10, 4800)))
    v = g.frozen()
    v.begin()
    t0 = time.perf_counter()
    for i in range(reps):
        v.report(1 + i % 4799, 0.0 + 1e-9 * i)
    return (time.perf_counter() - t0) / reps * 1e9


def timed_run(config: str, over: dict[str, Any], out: Path) -> dict[str, Any]:
    from gesp_evo.encodings import GENOMES
    from gesp_evo.environments.arena.env import ExploreArenaEnv
    from gesp_evo.environments.modular2d.env import Modular2DEnv
    from gesp_evo.evolvers.generational import GenerationalEA
    from gesp_evo.evolvers.nipes import NIPES
    from gesp_evo.experiment.store import Store

    cfg, raw = load_experiment(ROOT / config, over)
    tm = Timers()
    for env_cls in (Modular2DEnv, ExploreArenaEnv):
        tm.wrap(env_cls, "step", "physics step (env.step)")
        tm.wrap(env_cls, "reset", "env reset / body build")
        if "set_body" in env_cls.__dict__:
            tm.wrap(env_cls, "set_body", "env reset / body build")
    for cls in {c for c in GENOMES.values() if "decode" in c.__dict__}:
        tm.wrap(cls, "decode", "genome decode")
    for cls in (GenerationalEA, NIPES):
        for name in ("ask", "tell"):
            if name in cls.__dict__:
                tm.wrap(cls, name, "learner")
    from gesp_evo.evolvers.base import Learner

    for name in ("ask", "tell"):
        tm.wrap(Learner, name, "learner")
    tm.wrap(Store, "write_generation", "store")
    tm.wrap(GESP, "frozen", "stopper (frozen, end, report)")
    tm.wrap(GESP, "end", "stopper (frozen, end, report)")
    t0 = time.perf_counter()
    try:
        summary = run_experiment(cfg, raw, out, progress=False)
    finally:
        tm.restore()
    wall = time.perf_counter() - t0
    stops = cfg.stopper.type == "gesp"
    asked = summary.steps if stops else 0
    report_s = asked * report_cost_ns() * 1e-9
    parts = dict(tm.seconds)
    parts["stopper (frozen, end, report)"] = parts.get("stopper (frozen, end, report)", 0.0) + report_s
    # the learner's base-class methods run inside the subclass ones: count the outer layer once
    inner = sum(parts.values())
    parts["rest (rollout loop, executor, runner)"] = max(0.0, wall - inner)
    return {"wall": wall, "evaluations": summary.evaluations, "steps": summary.steps,
            "parts": parts}


def split_table(name: str, runs: dict[str, dict[str, Any]]) -> None:
    print(f"\n## {name}: where the wall time goes (serial, stopper_sync 1)\n")
    keys = list(runs)
    print("| part | " + " | ".join(keys) + " |")
    print("|---|" + "---|" * len(keys))
    parts = sorted({p for r in runs.values() for p in r["parts"]},
                   key=lambda p: -runs[keys[-1]]["parts"].get(p, 0.0))
    for p in parts:
        cells = [f"{100 * r['parts'].get(p, 0.0) / r['wall']:.1f} %" for r in runs.values()]
        print(f"| {p} | " + " | ".join(cells) + " |")
    for label, key in (("wall seconds", "wall"), ("evaluations", "evaluations"),
                       ("simulated steps", "steps")):
        print(f"| {label} | " + " | ".join(f"{r[key]:,.1f}" if key == "wall" else f"{r[key]:,}"
                                          for r in runs.values()) + " |")
    print("| evaluations / s | " + " | ".join(f"{r['evaluations'] / r['wall']:.1f}"
                                             for r in runs.values()) + " |")
    print("| steps / s | " + " | ".join(f"{r['steps'] / r['wall']:,.0f}" for r in runs.values())
          + " |")
    if len(runs) == 2:
        std, gesp = runs[keys[0]], runs[keys[1]]
        eps = (gesp["evaluations"] / gesp["wall"]) / (std["evaluations"] / std["wall"])
        fpe = (std["steps"] / std["evaluations"]) / (gesp["steps"] / gesp["evaluations"])
        print(f"\nevaluations/s GESP / Standard = {eps:.2f}; frames per evaluation Standard / GESP "
              f"= {fpe:.2f}; the seconds keep {eps / fpe:.2f} of the frame savings (target >= 0.8)")
        # keep = (GESP frames/s) / (Standard frames/s) = (physics s per frame, Standard / GESP)
        #        x (physics share, GESP / Standard): what the bodies cost, and what the run adds
        phys = "physics step (env.step)"
        if std["parts"].get(phys) and gesp["parts"].get(phys):
            per_frame = ((std["parts"][phys] / std["steps"])
                         / (gesp["parts"][phys] / gesp["steps"]))
            share = ((gesp["parts"][phys] / gesp["wall"]) / (std["parts"][phys] / std["wall"]))
            print(f"  = {per_frame:.2f} (physics per frame, Standard / GESP: the bodies each run "
                  f"simulated) x {share:.2f} (physics share of wall time, GESP / Standard: what "
                  f"the run adds around each evaluation)")


def fastest_runs(arms: dict[str, tuple[str, dict[str, Any]]], repeats: int, tmp: Path,
                 tag: str) -> dict[str, dict[str, Any]]:
    """Each arm (config, overrides) timed ``repeats`` times, the arms interleaved; each arm's
    fastest run is kept (the runs are identical, so this only filters out machine noise)."""
    runs: dict[str, dict[str, Any]] = {}
    for rep in range(repeats):
        for arm, (config, over) in arms.items():
            r = timed_run(config, over, tmp / f"{tag}_{arm}_{rep}")
            if arm not in runs or r["wall"] < runs[arm]["wall"]:
                runs[arm] = r
    return runs


def same_bodies(population: int, repeats: int, tmp: Path) -> None:
    """Both 2D configs for their first generation only: the same random bodies (one seed gives
    both arms the same initial population and evaluation seeds), Standard's run to the end,
    GESP's stopped. At an equal frame budget the GESP run has evolved for more generations and
    simulates other, mostly larger bodies, whose frames cost more; here the bodies are equal,
    so the ratio shows only what the run adds around each evaluation."""
    std, gesp, _ = WORLDS["2D L-System"]
    over = {"budget.generations": 1, "learner.population": population,
            "reevaluate.each_generation": False, "stopper_sync": 1}
    runs = fastest_runs({"Standard": (std, over), "GESP": (gesp, over)}, repeats, tmp, "same")
    split_table(f"2D L-System, same bodies (generation 0 of both configs, population "
                f"{population})", runs)


def _serial_run(config: str, over: dict[str, Any], out: str) -> int:
    cfg, raw = load_experiment(ROOT / config, over)
    return run_experiment(cfg, raw, Path(out), progress=False).evaluations


def two_at_once(config: str, over: dict[str, Any], tmp: Path) -> float:
    """Evaluations per second of two independent serial runs side by side (two processes): what
    this machine's two cores give when nothing is shared, the ceiling of any executor."""
    import multiprocessing as mp
    from concurrent.futures import ProcessPoolExecutor

    with ProcessPoolExecutor(2, mp_context=mp.get_context("spawn")) as pool:
        warm = {**over, "budget.steps": 1000}  # imports and the world built before the clock
        list(pool.map(_serial_run, [config] * 2, [warm] * 2, [str(tmp / "w0"), str(tmp / "w1")]))
        t0 = time.perf_counter()
        futs = [pool.submit(_serial_run, config, over, str(tmp / f"two_{k}")) for k in range(2)]
        evals = sum(f.result() for f in futs)
        return evals / (time.perf_counter() - t0)


def parallel(frames: int, repeats: int, tmp: Path) -> None:
    """One GESP run on 1 worker, 2 process workers and 2 Ray workers (speculative), the arms
    interleaved ``repeats`` times; each arm's fastest run is reported. Ray's local instance is
    started before its run's clock (``ray.init`` takes seconds, once per session, and a cluster
    user pays it once) and shut down after it: its daemons take CPU from whatever else runs.
    The process pool's start-up is inside the run, as a user sees it."""
    print(f"\n## One GESP run (2D L-System, stopper_sync 1, {frames:,} frames): workers "
          f"(fastest of {repeats}, interleaved)\n")
    base = {"budget.steps": frames, "reevaluate.each_generation": False}
    variants: dict[str, dict[str, Any]] = {
        "serial (1 worker)": {},
        "process, 2 workers, speculative": {"executor.type": "process", "executor.workers": 2,
                                            "executor.speculative": True},
        "ray, 2 workers, speculative": {"executor.type": "ray", "executor.workers": 2,
                                        "executor.speculative": True},
    }
    try:
        import ray
    except ImportError:
        ray = None
        del variants["ray, 2 workers, speculative"]
    best: dict[str, tuple[float, Any, dict[str, Any]]] = {}
    rows_of: dict[str, list[Any]] = {}
    rounds: list[dict[str, float]] = []
    try:
        for rep in range(repeats):
            rates: dict[str, float] = {}
            for label, over in variants.items():
                out = tmp / f"{label.split()[0]}_{rep}"
                cfg, raw = load_experiment(ROOT / "configs/modular2d/lsystem_gesp_paper.yaml",
                                           {**base, **over})
                if ray is not None and over.get("executor.type") == "ray":
                    ray.init(num_cpus=2, log_to_driver=False)
                t0 = time.perf_counter()
                s = run_experiment(cfg, raw, out, progress=False)
                wall = time.perf_counter() - t0
                if ray is not None and ray.is_initialized():
                    ray.shutdown()
                conn = sqlite3.connect(out / "run.db")
                rows_of[label] = conn.execute(
                    "SELECT fitness, steps, outcome, eligible FROM evaluations ORDER BY id"
                ).fetchall()
                spec = conn.execute("SELECT value FROM meta WHERE key = 'speculation'").fetchone()
                conn.close()
                stats = (json.loads(spec[0]) if spec else
                         {"speculative_steps": 0, "cuts": 0, "reruns": 0})
                rates[label] = s.evaluations / wall
                if label not in best or wall < best[label][0]:
                    best[label] = (wall, s, stats)
            rates["ceiling"] = two_at_once("configs/modular2d/lsystem_gesp_paper.yaml", base,
                                           tmp / f"two_{rep}")
            rounds.append(rates)
    finally:
        if ray is not None:
            ray.shutdown()
    print("| executor | fastest wall s | evaluations / s | vs 1 worker, fastest | vs 1 worker, "
          "median of rounds | per round | speculative steps | cuts | re-runs | store = serial |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    ref = "serial (1 worker)"
    ref_rate = best[ref][1].evaluations / best[ref][0]
    for label, (wall, s, stats) in best.items():
        rate = s.evaluations / wall
        ratios = [r[label] / r[ref] for r in rounds]
        per_round = ", ".join(f"{x:.2f}x" for x in ratios)
        share = stats["speculative_steps"] / max(s.steps, 1)
        print(f"| {label} | {wall:.1f} | {rate:.1f} | {rate / ref_rate:.2f}x | "
              f"{statistics.median(ratios):.2f}x | {per_round} | "
              f"{stats['speculative_steps']:,} ({100 * share:.1f} %) | {stats['cuts']} | "
              f"{stats['reruns']} | {rows_of[label] == rows_of[ref]} |")
    ceiling = [r["ceiling"] / r[ref] for r in rounds]
    print(f"| two independent serial runs at once (the machine's ceiling) | | | | "
          f"{statistics.median(ceiling):.2f}x | " + ", ".join(f"{x:.2f}x" for x in ceiling)
          + " | | | | |")
    print("\n(a round runs the arms back to back, so its ratios share the machine's state; runs "
          "of one arm vary by up to a fifth from round to round on a shared 2-core VM)")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--frames", type=int, default=300_000, help="2D budget per run")
    ap.add_argument("--arena-steps", type=int, default=15_000, help="arena budget per run")
    which = ap.add_mutually_exclusive_group()
    which.add_argument("--no-parallel", action="store_true", help="skip the worker comparison")
    ap.add_argument("--worker-rounds", type=int, default=3,
                    help="interleaved rounds of the 1 / 2 / 2-Ray worker runs")
    which.add_argument("--only-workers", action="store_true",
                    help="run only the worker comparison")
    ap.add_argument("--same-bodies", type=int, default=200, metavar="POPULATION",
                    help="2D: also run both configs' generation 0 at this population (the same "
                         "bodies in both arms); 0 skips it")
    ap.add_argument("--repeats", type=int, default=2,
                    help="runs of each arm, interleaved; the fastest of each is reported (the "
                         "runs are identical, so this only filters out machine noise)")
    args = ap.parse_args()
    tmp = Path(tempfile.mkdtemp(prefix="run_overhead_"))
    try:
        for name, (std, gesp, kind) in ({} if args.only_workers else WORLDS).items():
            budget = args.frames if kind == "frames" else args.arena_steps
            over = {"budget.steps": budget}
            if kind == "frames":
                over["reevaluate.each_generation"] = False
            arms = {"Standard": (std, {**over, "stopper_sync": 1}), "GESP": (gesp, over)}
            split_table(name, fastest_runs(arms, args.repeats, tmp, kind))
        if args.same_bodies and not args.only_workers:
            same_bodies(args.same_bodies, args.repeats, tmp)
        if not args.no_parallel:
            parallel(args.frames, args.worker_rounds, tmp)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


if __name__ == "__main__":
    main()
