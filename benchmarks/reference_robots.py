"""Fidelity of the pymunk world against the original Box2D world, robot by robot.

Rebuilds the original's initial population for seed 2 (``reference_initial_population``),
simulates the first 30 robots for 4800 frames without stopping, and compares with the
reference run of the original simulator (``tests/data/reference_initpop_seed2.csv``): tree
nodes, built bodies and joints (must match exactly), the final objective f and the
problem-specific (wall of death) kill frame. Targets: medians within 0.5 and 15 frames of the
reference's 4.99 and 124.

    python benchmarks/reference_robots.py [--robots 30]
"""

from __future__ import annotations

import argparse
import csv
import time
from pathlib import Path

import numpy as np

from gesp_evo.encodings import reference_initial_population
from gesp_evo.environments.modular2d.env import Modular2DEnv
from gesp_evo.evaluation import rollout
from gesp_evo.stopping import ProgressRate

DATA = Path(__file__).resolve().parents[1] / "tests" / "data" / "reference_initpop_seed2.csv"


def kill_frame(curve: np.ndarray, rate: float = 0.04) -> int | None:
    """First frame where the accumulated wall passes the root (as ProgressRate decides)."""
    s = ProgressRate(rate)
    s.begin()
    for t, f in enumerate(curve, start=1):
        if s.report(t, float(f)):
            return t
    return None


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--robots", type=int, default=30)
    args = ap.parse_args()
    with DATA.open() as fh:
        ref = list(csv.DictReader(fh))[: args.robots]
    genomes = reference_initial_population(2, size=args.robots)
    env = Modular2DEnv(None, "rough_seed4", mode="train", t_max=4800)
    rows = []
    t0 = time.perf_counter()
    frames = 0
    for g, r in zip(genomes, ref, strict=True):
        body = g.decode()
        env.set_body(body)
        counts = env.body_counts()
        ev = rollout(env, None, None, 4800)
        frames += ev.steps
        rows.append((int(r["idx"]), counts, ev, kill_frame(ev.curve), r))
    wall = time.perf_counter() - t0
    print("| # | nodes | bodies | joints | f (ours) | f (original) | kill frame (ours) | "
          "kill frame (original) |")
    print("|---|---|---|---|---|---|---|---|")
    match = 0
    for idx, counts, ev, kf, r in rows:
        same = (counts["n_tree_nodes"], counts["n_bodies"], counts["n_joints"]) == (
            int(r["n_tree_nodes"]), int(r["n_bodies"]), int(r["n_joints"]))
        match += same
        print(f"| {idx} | {counts['n_tree_nodes']}/{r['n_tree_nodes']} | {counts['n_bodies']}/"
              f"{r['n_bodies']} | {counts['n_joints']}/{r['n_joints']} | {ev.fitness:.3f} | "
              f"{float(r['final_f']):.3f} | {kf} | {r['ps_kill_frame']} |")
    ours_f = np.median([ev.fitness for _, _, ev, _, _ in rows])
    ref_f = np.median([float(r["final_f"]) for *_, r in rows])
    ours_k = np.median([kf for _, _, _, kf, _ in rows if kf is not None])
    ref_k = np.median([int(r["ps_kill_frame"]) for *_, r in rows])
    err = np.array([ev.fitness - float(r["final_f"]) for _, _, ev, _, r in rows])
    print(f"\ncounts (tree nodes, bodies, joints) identical: {match}/{len(rows)}")
    print(f"median final f: ours {ours_f:.3f}, original {ref_f:.3f} (|diff| {abs(ours_f - ref_f):.3f},"
          f" target <= 0.5)")
    print(f"median kill frame: ours {ours_k:.0f}, original {ref_k:.0f} "
          f"(|diff| {abs(ours_k - ref_k):.0f}, target <= 15)")
    print(f"per-robot |f - f_original|: median {np.median(np.abs(err)):.3f}, "
          f"max {np.max(np.abs(err)):.3f}")
    print(f"{frames:,} simulated frames in {wall:.1f} s ({frames / wall:,.0f} frames/s)")


if __name__ == "__main__":
    main()
