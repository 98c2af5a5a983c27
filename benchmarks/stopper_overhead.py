"""What a stopper costs inside the rollout loop, on Pendulum-v1 (the cheapest step we run).

Prints the cost of one ``report`` call for each stopper (with a reference in place, so GESP runs
its full comparison; the body pruners as frozen copies after 1000 earlier curves), what the
body pruners' ``frozen()`` and ``end()`` cost as their history grows, and the share of rollout
time spent in the stopper, measured two ways side by side in one process: (a) per-call cost x
calls / rollout time, and (b) the difference between rollouts with GESP and with no stopper at
all. Target: at most 2 %.

    python benchmarks/stopper_overhead.py [--episodes 200]
"""

from __future__ import annotations

import argparse
import time
from types import SimpleNamespace

import gymnasium as gym
import numpy as np

from gesp_evo.controllers.linear import MLPPolicy
from gesp_evo.evaluation import rollout
from gesp_evo.stopping import (
    GESP,
    AnyOf,
    Median,
    NeverStop,
    NoGain,
    NoProgress,
    ProgressRate,
    Rungs,
    Stopper,
)

T_MAX = 200


def per_call_ns(stopper: Stopper, curve: list[float], repeats: int) -> float:
    """Mean ns per ``report`` call over whole episodes that are never stopped."""
    best = float("inf")
    for _ in range(5):
        t0 = time.perf_counter_ns()
        for _ in range(repeats):
            stopper.begin()
            for t, f in enumerate(curve, start=1):
                stopper.report(t, f)
        best = min(best, (time.perf_counter_ns() - t0) / (repeats * len(curve)))
    return best


def with_history(stopper: Stopper, bodies: int) -> Stopper:
    """``stopper`` after ``end`` has seen ``bodies`` full-length curves of different heights."""
    for i in range(bodies):
        curve = [-2.0 * t + 0.001 * i for t in range(1, T_MAX + 1)]
        stopper.end(SimpleNamespace(fitness=curve[-1], steps=T_MAX, outcome="completed",
                                    eligible=True, curve=curve))
    return stopper


def history_costs() -> None:
    """Microseconds per ``frozen()`` and per ``end()`` after ``n`` earlier curves."""
    print("\n| body pruner | earlier curves | us per frozen() | us per end() |")
    print("|---|---|---|---|")
    for label, make in (("median", lambda: Median(startup=1)), ("rungs", lambda: Rungs(eta=2))):
        for n in (10, 1000):
            s = with_history(make(), n)
            t0 = time.perf_counter_ns()
            for _ in range(1000):
                s.frozen()
            freeze = (time.perf_counter_ns() - t0) / 1000 / 1e3
            t0 = time.perf_counter_ns()
            with_history(s, 20)
            end = (time.perf_counter_ns() - t0) / 20 / 1e3
            print(f"| {label} | {n} | {freeze:.2f} | {end:.1f} |")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--episodes", type=int, default=200)
    args = ap.parse_args()
    ref = [-float(t) for t in range(1, T_MAX + 1)]
    up = [-0.5 * t for t in range(1, T_MAX + 1)]  # better than the reference: never stopped

    def gesp() -> GESP:
        g = GESP(T_MAX, grace_fraction=0.2, rule="paper")
        g.load_state_dict({"reference": ref})
        return g

    stoppers = {
        "never": NeverStop(),
        "gesp (paper rule)": gesp(),
        "gesp (simple rule)": GESP(T_MAX, grace_fraction=0.2, rule="simple"),
        "progress_rate": ProgressRate(-5.0, offset=0.0),
        "no_progress": NoProgress(1000),
        "any_of(gesp, progress_rate)": AnyOf(gesp(), ProgressRate(-5.0)),
        "no_gain": NoGain(),
        "median (interval 1)": with_history(Median(startup=1), 1000).frozen(),
        "rungs (eta 2)": with_history(Rungs(eta=2), 1000).frozen(),
    }
    stoppers["gesp (simple rule)"].load_state_dict({"reference": ref})
    print("| stopper | ns per report() |")
    print("|---|---|")
    costs = {}
    for name, s in stoppers.items():
        costs[name] = per_call_ns(s, up, 2000)
        print(f"| {name} | {costs[name]:.0f} |")
    history_costs()

    env = gym.make("Pendulum-v1", disable_env_checker=True)
    policy = MLPPolicy(env.observation_space, env.action_space)
    policy.set_params(np.random.default_rng(0).normal(size=policy.n_params))
    # a GESP whose reference is far below anything, so every episode runs to t_max
    g = GESP(T_MAX, grace_fraction=0.2, rule="paper")
    g.load_state_dict({"reference": [-1e9] * T_MAX})
    times = {"never": [], "gesp": []}
    for i in range(args.episodes):  # interleaved, so drift hits both alike
        for name, s in (("never", NeverStop()), ("gesp", g)):
            ev = rollout(env, policy, s, T_MAX, seed=i)
            assert ev.steps == T_MAX
            times[name].append(ev.wall_seconds)
    t_never = float(np.median(times["never"]))
    t_gesp = float(np.median(times["gesp"]))
    share_a = costs["gesp (paper rule)"] * 1e-9 * T_MAX / t_gesp
    share_b = (t_gesp - t_never) / t_gesp
    print(f"\nPendulum-v1 rollout of {T_MAX} steps (median of {args.episodes}, interleaved): "
          f"{1e6 * t_never / T_MAX:.1f} us/step without a stopper, "
          f"{1e6 * t_gesp / T_MAX:.1f} us/step with GESP")
    print(f"share of rollout time in GESP.report: (a) per-call cost x calls = {100 * share_a:.2f} %"
          f", (b) difference of medians = {100 * share_b:.2f} %  (target <= 2 %)")
    print(f"simulated steps: {2 * args.episodes * T_MAX:,}")


if __name__ == "__main__":
    main()
