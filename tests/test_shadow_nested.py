"""``gesp-evo shadow --body-stopper``: body stoppers replayed on a nested run's complete learning
curves must decide as a live run with that body stopper decides, on the bodies the two runs
share, and as an independent recomputation of each rule from the stored curves; the table's
numbers are the store's; bad input is one line, exit 2, nothing written. Tiny 2D nested runs
(about a second each), made once for the module."""

from __future__ import annotations

import math
import sqlite3
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import yaml

from gesp_evo.analysis import shadow_nested as N
from gesp_evo.cli import main
from gesp_evo.experiment.config import load_experiment
from gesp_evo.experiment.runner import run_experiment
from tests.body_stopper_runs import RULES, STOPPERS, bodies_of, run

ROOT = Path(__file__).resolve().parents[1]
#: a first outer generation of 6 bodies in chunks of 2, so the peers' rules decide inside it
BASE: dict[str, Any] = {"learner.mu": 6, "learner.lambda": 6, "nested.body_stopper_sync": 2,
                        "budget.generations": 3}
LIVE = {**STOPPERS, "gesp": {"type": "gesp", "grace_fraction": 0.34, "rule": "paper"}}


# one worker runs them all: the module's runs are made once, not on every pytest-xdist worker
# that gets one of its tests
pytestmark = pytest.mark.xdist_group("shadow_nested")


@pytest.fixture(scope="module")
def runs(tmp_path_factory) -> dict[str, Path]:
    """The Standard nested run (no body stopper: every learning curve complete) and a live run
    with each body stopper, from the same seeds; run directories by name."""
    tmp = tmp_path_factory.mktemp("nested")
    out = {"standard": run(tmp, "standard", **BASE, **{"nested.body_stopper": None})[0].parent}
    for name, cfg in LIVE.items():
        out[name] = run(tmp, name, **BASE, **{"nested.body_stopper": cfg})[0].parent
    return out


@pytest.mark.parametrize("name", sorted(LIVE))
def test_replayed_decisions_equal_the_live_runs_on_the_bodies_they_share(runs, name):
    stored = N.load_nested(runs["standard"])
    replayed = N.replay_bodies(stored, N.build_for(stored, LIVE[name]))
    live, standard = bodies_of(runs[name] / "run.db"), bodies_of(runs["standard"] / "run.db")
    shared = 0  # the live run's bodies are the stored ones until evolution first differs
    while (shared < min(len(live), len(standard))
           and live[shared]["genome"] == standard[shared]["genome"]):
        shared += 1
    assert shared >= 6  # the whole first generation, at least
    got = [(d.halted_at, d.outcome, d.eligible, d.fitness, d.inner_evaluations, d.steps)
           for d in replayed[:shared]]
    want = [(b["inner_evaluations"] if b["outcome"] == "stopped" else None, b["outcome"],
             b["eligible"], b["fitness"], b["inner_evaluations"], b["steps"])
            for b in live[:shared]]
    assert got == want
    halted = [g for g in got if g[0] is not None]
    assert halted and len(halted) < shared  # the comparison saw the stopper halt and not halt


def recompute(bodies: list[dict[str, Any]], decide: Any, sync: int) -> list[int | None]:
    """Each body's halt (None: none) by the rule ``decide`` written out in
    tests/test_body_stoppers_nested.py: peers frozen per chunk of ``sync`` bodies of an outer
    generation, a halted peer counting with its curve up to the halt, a body with no joint
    (one evaluation, no learning) never judged."""
    out: list[int | None] = []
    peers: list[np.ndarray] = []
    for g in sorted({b["generation"] for b in bodies}):
        mine = [b for b in bodies if b["generation"] == g]
        for lo in range(0, len(mine), sync):
            chunk = mine[lo:lo + sync]
            ts = [decide(b["learning_curve"], list(peers)) if b["controller"] != [] else None
                  for b in chunk]
            out += ts
            peers += [b["learning_curve"][:t] if t else b["learning_curve"]
                      for b, t in zip(chunk, ts, strict=True) if b["outcome"] != "failed"]
    return out


@pytest.mark.parametrize("name", sorted(RULES))
def test_replayed_decisions_equal_an_independent_recomputation_from_the_curves(runs, name):
    stored = N.load_nested(runs["standard"])
    replayed = [d.halted_at for d in N.replay_bodies(stored, N.build_for(stored, STOPPERS[name]))]
    want = recompute(bodies_of(runs["standard"] / "run.db"), RULES[name], BASE[
        "nested.body_stopper_sync"])
    assert replayed == want
    assert any(t is not None for t in want) and any(t is None for t in want)


def _inner_steps(db: Path) -> dict[int, list[int]]:
    conn = sqlite3.connect(db)
    try:
        out: dict[int, list[int]] = {}
        for bid, steps in conn.execute("SELECT body_id, steps FROM inner_evaluations "
                                       "ORDER BY rowid"):
            out.setdefault(bid, []).append(steps)
        return out
    finally:
        conn.close()


def expected_row(db: Path, name: str, setting: str) -> str:
    """The shadow table's row for body stopper ``name``, from the store and ``recompute``."""
    bodies = bodies_of(db)
    sync = BASE["nested.body_stopper_sync"]
    halts = recompute(bodies, RULES[name], sync)
    steps = _inner_steps(db)
    inner_total = sum(len(b["learning_curve"]) for b in bodies)
    inner_saved = sum(len(b["learning_curve"]) - t for b, t in zip(bodies, halts, strict=True) if t)
    steps_total = sum(sum(steps[b["evaluation_id"]]) for b in bodies)
    steps_saved = sum(sum(steps[b["evaluation_id"]][t:])
                      for b, t in zip(bodies, halts, strict=True) if t)
    # false stops: a halted body whose finished fitness beats the best usable body of the
    # chunks before its own (halted bodies count with their halted fitness if eligible)
    eligible_halt = name == "no_gain"
    known, k, n, regrets, running = None, 0, 0, [], None
    for i, (b, t) in enumerate(zip(bodies, halts, strict=True)):
        if sum(1 for x in bodies[:i] if x["generation"] == b["generation"]) % sync == 0:
            known = running  # a chunk starts: it knows the bodies of the chunks before
        if t and known is not None:
            n += 1
            k += b["fitness"] > known
            regrets.append(max(0.0, b["fitness"] - known))
        f, ok = (b["learning_curve"][t - 1], eligible_halt) if t else (b["fitness"], b["eligible"])
        if ok and b["outcome"] != "failed" and math.isfinite(f):
            running = f if running is None else max(running, f)
    z = 1.959963984540054
    p = k / n
    centre = (p + z * z / (2 * n)) / (1 + z * z / n)
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / (1 + z * z / n)
    lo = 0.0 if k == 0 else centre - half  # exactly 0 / 1 at the ends
    hi = 1.0 if k == n else centre + half
    best = max(range(len(bodies)), key=lambda i: (bodies[i]["fitness"] if bodies[i]["eligible"]
                                                  else -math.inf, -i))
    halted = sum(1 for t in halts if t)
    return (f"| modular2d / rough_seed4 / lsystem | `{setting}` | 1 | {halted}/{len(bodies)} | "
            f"{inner_saved:,} ({100 * inner_saved / inner_total:.0f} %) | "
            f"{steps_saved:,} ({100 * steps_saved / steps_total:.0f} %) | "
            f"{k}/{n} = {p:.3g} [{lo:.3g}, {hi:.3g}] | "
            f"{sum(regrets) / n:.4g} / {max(regrets):.4g} | {int(bool(halts[best]))}/1 |")


def test_the_shadow_table_holds_the_stores_numbers(runs, tmp_path, capsys):
    listed = tmp_path / "stoppers.yaml"
    listed.write_text(yaml.safe_dump([STOPPERS["median"], STOPPERS["rungs"]], sort_keys=False))
    out = tmp_path / "o"
    assert main(["shadow", str(runs["standard"]), "--body-stopper", "{type: no_gain}",
                 "--body-stopper", str(listed), "--out", str(out)]) == 0
    text = (out / "shadow.md").read_text()
    assert text.startswith("# Shadow replay of body stoppers\n") and text in (
        "# Shadow replay of body stoppers\n\n" + capsys.readouterr().out)
    rows = [line for line in text.splitlines() if line.startswith("| modular2d")]
    db = runs["standard"] / "run.db"
    assert rows == [expected_row(db, "no_gain", "{type: no_gain}"),
                    expected_row(db, "median", "{type: median, startup: 1}"),
                    expected_row(db, "rungs", "{type: rungs, eta: 2}")]
    assert (out / "shadow.png").stat().st_size > 10_000


@pytest.fixture(scope="module")
def flat_run(tmp_path_factory) -> Path:
    cfg, raw = load_experiment(ROOT / "configs/classic/pendulum_gesp.yaml",
                               {"budget.steps": 1000, "reevaluate.final_episodes": 0})
    out = tmp_path_factory.mktemp("flat") / "flat"
    run_experiment(cfg, raw, out, progress=False)
    return out


@pytest.mark.parametrize("which, args, needle", [
    ("standard", ["--body-stopper", "{type: percentile, q: 0}"],
     "--body-stopper {type: percentile, q: 0}: q must be in (0, 100)"),
    ("standard", ["--body-stopper", "{type: rungs, eta: 1}"],
     "--body-stopper {type: rungs, eta: 1}: eta must be an integer >= 2, got 1"),
    ("standard", ["--body-stopper", "{type: nope}"], "does not match any of the expected tags"),
    ("standard", ["--body-stopper", "{type: no_gain, ratioo: 0.5}"],
     "--body-stopper {type: no_gain, ratioo: 0.5}: ratioo: unknown field"),
    ("standard", ["--body-stopper", "{type: no_gain"], "--body-stopper '{type: no_gain': not YAML"),
    ("standard", ["--body-stopper", "3"], "expected a body stopper mapping"),
    ("standard", ["--body-stopper", "missing.yaml"], "--body-stopper: no such file: missing.yaml"),
    ("standard", ["--body-stopper", "{type: no_movement}"], "no_movement reads a step's info"),
    ("standard", ["--body-stopper", "{type: gesp, t_grace: 100}"],
     "body_stopper: t_grace must satisfy 0 <= t_grace < t_max=6, got 100"),
    ("standard", ["--body-stopper", "{type: no_gain}", "--tgrace", "0.1"],
     "--tgrace replays evaluation stoppers on a flat shadow run"),
    ("standard", [], "a nested run: name the body stoppers to replay with --body-stopper"),
    ("median", ["--body-stopper", "{type: no_gain}"],
     "this nested run had a body stopper, so its halted bodies' learning curves are incomplete"),
    ("flat", ["--body-stopper", "{type: no_gain}"], "not a nested run"),
])
def test_bad_input_is_one_line_exit_2_and_writes_nothing(runs, flat_run, tmp_path, capsys,
                                                         which, args, needle):
    where = flat_run if which == "flat" else runs[which]
    out = tmp_path / "o"
    assert main(["shadow", str(where), *args, "--out", str(out)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and needle in err[0], err
    if which != "standard" or not args or "{type: gesp" in args[1]:
        assert str(where) in err[0]  # a problem of the run (or of a stopper on it) names it
    assert not out.exists()
