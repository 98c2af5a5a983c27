"""Fidelity of the pymunk world against the original Box2D world, per body-count bin.

Reads a reference CSV of robots run in the original simulator (columns ``seed, idx,
n_tree_nodes, n_bodies, n_joints, steps, final_f, ps_kill_frame, ...``; a file without a
``seed`` column, such as the seed-2 one, takes ``--seed``), rebuilds each robot from the
original's initial population of its seed, runs it in train mode for 4800 frames without a
stopper and prints, per bin of built bodies (1, 2-5, 6-15, 16-30, 31+):

- n, and whether tree-node / body / joint counts are identical for every robot;
- median final f in both worlds, the share of robots with abs(delta f) > 1 and the 90th
  percentile of abs(delta f);
- the share of episodes that end before 4800 frames (x < 0), original / project, and the
  exact McNemar p on the paired outcomes (robots that end early in one world only; the
  shares are of ~70 robots in the large bins, so one robot is 1.4 points);
- the KS p-value on final f rounded to 1e-3 (``scipy.stats.ks_2samp``);
- robots past f > 20 (both worlds), the smallest final f;
- the problem-specific (wall of death, 0.04 per frame) kill frame: median abs(delta) and the
  share within 5 frames.

Why bins: the median robot is a single box that never moves, so a whole-population median hides
how large bodies behave, and evolution selects the tail. With ``--traj`` (the matching npz of
per-frame f, keyed ``s{seed}_i{idx}`` or ``arr_{k}``) it also prints, per bin, the median frame
at which the two trajectories first part by more than 0.1 m. ``--out`` writes the per-robot
results as CSV.

    python benchmarks/reference_robots.py ../shared/specs/reference_initpop_seeds4-33.csv \\
        [--traj ../shared/specs/reference_initpop_seeds4-33_traj.npz] [--limit N] [--out F]
"""

from __future__ import annotations

import argparse
import ast
import csv
import dataclasses
import math
import time
from pathlib import Path

import numpy as np
from scipy.stats import binomtest, ks_2samp

from gesp_evo.encodings import reference_initial_population
from gesp_evo.environments.modular2d.builder import PhysicsParams
from gesp_evo.environments.modular2d.env import Modular2DEnv
from gesp_evo.evaluation import rollout
from gesp_evo.stopping import ProgressRate

DATA = Path(__file__).resolve().parents[1] / "tests" / "data" / "reference_initpop_seed2.csv"
BINS = ((1, 1), (2, 5), (6, 15), (16, 30), (31, 10**9))
T_MAX = 4800


def bin_label(lo: int, hi: int) -> str:
    """'1', '2-5', ..., '31+'."""
    if lo == hi:
        return str(lo)
    return f"{lo}+" if hi >= 10**9 else f"{lo}-{hi}"


def kill_frame(curve: np.ndarray, rate: float = 0.04) -> int | None:
    """First frame where the accumulated wall passes the root (as ProgressRate decides)."""
    s = ProgressRate(rate)
    s.begin()
    for t, f in enumerate(curve, start=1):
        if s.report(t, float(f)):
            return t
    return None


def parted_at(ours: np.ndarray, theirs: np.ndarray, tol: float = 0.1) -> int:
    """First frame (1-based) where the two f curves differ by more than ``tol``; the common
    length + 1 if they never do."""
    n = min(len(ours), len(theirs))
    bad = np.flatnonzero(np.abs(ours[:n] - theirs[:n]) > tol)
    return int(bad[0]) + 1 if bad.size else n + 1


def simulate(
    rows: list[dict[str, str]], default_seed: int, traj, physics: PhysicsParams | None = None
) -> list[dict[str, float]]:
    """Run every reference robot in the project's world; one result dict per robot."""
    env = Modular2DEnv(None, "rough_seed4", mode="train", t_max=T_MAX, physics=physics)
    by_seed: dict[int, list] = {}
    out = []
    for k, r in enumerate(rows):
        seed = int(r.get("seed", default_seed))
        idx = int(r["idx"])
        if seed not in by_seed or len(by_seed[seed]) <= idx:
            by_seed[seed] = reference_initial_population(seed, size=max(idx + 1, 20))
        env.set_body(by_seed[seed][idx].decode())
        counts = env.body_counts()
        ev = rollout(env, None, None, T_MAX)
        kf = kill_frame(ev.curve)
        res = {
            "seed": seed, "idx": idx,
            "bodies": int(r["n_bodies"]),
            "counts_ok": (counts["n_tree_nodes"], counts["n_bodies"], counts["n_joints"]) == (
                int(r["n_tree_nodes"]), int(r["n_bodies"]), int(r["n_joints"])),
            "f_ref": float(r["final_f"]), "f": float(ev.fitness),
            "steps_ref": int(r["steps"]), "steps": int(ev.steps),
            "kill_ref": int(r["ps_kill_frame"]), "kill": kf if kf is not None else T_MAX + 1,
            "parted": math.nan,
        }
        if traj is not None:
            key = f"s{seed}_i{idx}" if f"s{seed}_i{idx}" in traj else f"arr_{k}"
            res["parted"] = parted_at(ev.curve, np.asarray(traj[key], dtype=np.float64))
        out.append(res)
    return out


def table(results: list[dict[str, float]]) -> list[str]:
    """The per-bin comparison as markdown lines (see the module docstring)."""
    lines = [
        "| bodies | n | counts same | median f orig / ours | abs(df) > 1 | abs(df) p90 | "
        "early end orig / ours | early end only orig / only ours (McNemar p) | KS p | "
        "f > 20 orig / ours | min f orig / ours | "
        "kill frame abs(d) median | kill within 5 | parted at (median frame) |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    groups = [(bin_label(lo, hi), [r for r in results if lo <= r["bodies"] <= hi])
              for lo, hi in BINS]
    groups.append(("all", results))
    for label, rs in groups:
        if not rs:
            continue
        fr = np.array([r["f_ref"] for r in rs])
        fo = np.array([r["f"] for r in rs])
        d = np.abs(fo - fr)
        er = np.mean([r["steps_ref"] < T_MAX for r in rs])
        eo = np.mean([r["steps"] < T_MAX for r in rs])
        only_ref = sum(1 for r in rs if r["steps_ref"] < T_MAX <= r["steps"])
        only_ours = sum(1 for r in rs if r["steps"] < T_MAX <= r["steps_ref"])
        discordant = only_ref + only_ours
        mcnemar = binomtest(only_ours, discordant, 0.5).pvalue if discordant else 1.0
        p = ks_2samp(np.round(fr, 3), np.round(fo, 3)).pvalue
        dk = np.abs(np.array([r["kill"] - r["kill_ref"] for r in rs]))
        parted = np.array([r["parted"] for r in rs])
        parted_s = "-" if np.all(np.isnan(parted)) else f"{np.nanmedian(parted):.0f}"
        lines.append(
            f"| {label} | {len(rs)} | {sum(r['counts_ok'] for r in rs)}/{len(rs)} | "
            f"{np.median(fr):.3f} / {np.median(fo):.3f} | {np.mean(d > 1):.1%} | "
            f"{np.percentile(d, 90):.3f} | {er:.1%} / {eo:.1%} | "
            f"{only_ref} / {only_ours} ({mcnemar:.2g}) | {p:.3g} | "
            f"{int(np.sum(fr > 20))} / {int(np.sum(fo > 20))} | {fr.min():.3f} / {fo.min():.3f} | "
            f"{np.median(dk):.0f} | {np.mean(dk <= 5):.0%} | {parted_s} |"
        )
    return lines


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("csv", nargs="?", default=str(DATA), help="reference CSV")
    ap.add_argument("--traj", default=None, help="matching npz of per-frame f (optional)")
    ap.add_argument("--seed", type=int, default=2, help="seed of a CSV without a seed column")
    ap.add_argument("--limit", type=int, default=None, help="first N robots only")
    ap.add_argument("--min-bodies", type=int, default=1, help="skip robots with fewer bodies")
    ap.add_argument("--max-bodies", type=int, default=10**9, help="skip robots with more bodies")
    ap.add_argument("--out", default=None, help="write per-robot results here (CSV)")
    ap.add_argument("--set", action="append", default=[], metavar="NAME=VALUE",
                    help="override a PhysicsParams field (what-if runs; repeatable)")
    args = ap.parse_args()
    physics = None
    if args.set:
        fields = {f.name: f for f in dataclasses.fields(PhysicsParams)}
        over = {}
        for item in args.set:
            name, _, value = item.partition("=")
            if name not in fields:
                ap.error(f"--set: PhysicsParams has no field {name!r}")
            over[name] = type(getattr(PhysicsParams(), name))(ast.literal_eval(value))
        physics = PhysicsParams(**over)
    with open(args.csv) as fh:
        rows = list(csv.DictReader(fh))
    rows = [r for r in rows if args.min_bodies <= int(r["n_bodies"]) <= args.max_bodies]
    rows = rows[: args.limit]
    traj = np.load(args.traj) if args.traj else None
    t0 = time.perf_counter()
    results = simulate(rows, args.seed, traj, physics)
    wall = time.perf_counter() - t0
    print(f"{len(results)} robots from {args.csv}, train mode, {T_MAX} frames, no stopper"
          + (f", physics overrides {args.set}" if args.set else ""))
    print("\n".join(table(results)))
    frames = sum(r["steps"] for r in results)
    print(f"\n{frames:,} simulated frames in {wall:.1f} s ({frames / wall:,.0f} frames/s)")
    if args.out:
        with open(args.out, "w", newline="") as fh:
            w = csv.DictWriter(fh, fieldnames=list(results[0]))
            w.writeheader()
            w.writerows(results)


if __name__ == "__main__":
    main()
