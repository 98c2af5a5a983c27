"""Solver-iteration rules of the 2D world compared on bodies the original never ran.

The rules are chosen here, not on the 600 reference robots of ``reference_robots.py`` (those
only check the choice). For the L-System initial populations of ``--seeds`` (20 bodies each,
the same generator as the reference robots, other seeds), every body of at least 16 built
modules runs in train mode for 4800 frames under each rule, with no stopper; the reference
rule is this world's own near-converged solve (180 iterations at every size). Per bin of
built modules (16-30, 31+) it prints the share of episodes that end early (x < 0), the paired
counts against the reference rule (bodies that end early under one rule only) with the exact
McNemar p, and the KS p of final f against the reference rule.

    python benchmarks/solver_rates.py [--seeds 100-199] \\
        [--rule NAME:FIELD=VALUE[,FIELD=VALUE...]]...

Without ``--rule`` it compares the defaults, 4 per joint at every size, 3 per joint at every
size and 3.5 per joint at every size. A field is a :class:`PhysicsParams` field.
"""

from __future__ import annotations

import argparse
import ast
import time

from scipy.stats import binomtest, ks_2samp

from gesp_evo.encodings import reference_initial_population
from gesp_evo.environments.modular2d.builder import PhysicsParams
from gesp_evo.environments.modular2d.env import Modular2DEnv, body_counts
from gesp_evo.evaluation import rollout

BINS = ((16, 30, "16-30"), (31, 10**9, "31+"))
T_MAX = 4800
REFERENCE = "180 iterations"
RULES = {
    "default": "",
    "4 per joint": "large_iterations_per_joint=4.0",
    "3 per joint": "iterations_per_joint=3.0,large_iterations_per_joint=3.0",
    "3.5 per joint": "iterations_per_joint=3.5,large_iterations_per_joint=3.5",
}


def parse_rule(text: str) -> PhysicsParams:
    """``FIELD=VALUE,...`` (empty: the defaults) as PhysicsParams."""
    over = {}
    for item in filter(None, text.split(",")):
        name, _, value = item.partition("=")
        over[name] = ast.literal_eval(value)
    return PhysicsParams(**over)


def parse_seeds(text: str) -> list[int]:
    """'100-199' or '4,7,9'."""
    if "-" in text:
        lo, hi = text.split("-")
        return list(range(int(lo), int(hi) + 1))
    return [int(s) for s in text.split(",")]


def run(seeds: list[int], rules: dict[str, PhysicsParams]) -> list[dict]:
    """One record per large body: its module count and (steps, final f) under every rule."""
    out = []
    for seed in seeds:
        for genome in reference_initial_population(seed, 20):
            body = genome.decode()
            modules = body_counts(body)["n_bodies"]
            if modules < BINS[0][0]:
                continue
            rec: dict = {"modules": modules}
            for name, physics in rules.items():
                ev = rollout(Modular2DEnv(body, physics=physics), None, None, T_MAX,
                             keep_curve=False)
                rec[name] = (ev.steps, float(ev.fitness))
            out.append(rec)
    return out


def table(records: list[dict], names: list[str]) -> list[str]:
    """Markdown rows: per bin and rule, early ends, paired counts and KS p against REFERENCE."""
    lines = ["| modules | n | rule | early end | early only here / only ref (McNemar p) "
             "| KS p of final f |", "|---|---|---|---|---|---|"]
    for lo, hi, label in BINS:
        b = [r for r in records if lo <= r["modules"] <= hi]
        if not b:
            continue
        ref_f = [r[REFERENCE][1] for r in b]
        for name in names:
            early = [r[name][0] < T_MAX for r in b]
            ref_early = [r[REFERENCE][0] < T_MAX for r in b]
            here = sum(e and not f for e, f in zip(early, ref_early, strict=True))
            there = sum(f and not e for e, f in zip(early, ref_early, strict=True))
            p = binomtest(here, here + there).pvalue if here + there else 1.0
            ks = ks_2samp([r[name][1] for r in b], ref_f).pvalue
            lines.append(f"| {label} | {len(b)} | {name} | {100 * sum(early) / len(b):.1f}% "
                         f"| {here} / {there} ({p:.2g}) | {ks:.2g} |")
    return lines


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", default="100-199", help="populations to run ('100-199')")
    ap.add_argument("--rule", action="append", default=[], metavar="NAME:FIELD=VALUE,...",
                    help="a rule to compare (repeatable; default: the defaults and 3 others)")
    args = ap.parse_args()
    texts = dict(r.split(":", 1) for r in args.rule) if args.rule else dict(RULES)
    rules = {REFERENCE: parse_rule("iterations=180,iterations_per_joint=0.0")}
    rules.update({name: parse_rule(text) for name, text in texts.items()})
    t0 = time.perf_counter()
    records = run(parse_seeds(args.seeds), rules)
    print(f"{len(records)} bodies of 16+ modules, seeds {args.seeds}, train mode, {T_MAX} "
          f"frames, against {REFERENCE} ({time.perf_counter() - t0:.0f} s)")
    print("\n".join(table(records, [REFERENCE, *texts])))


if __name__ == "__main__":
    main()
