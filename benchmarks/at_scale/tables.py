"""The grid's tables, from the committed rows alone: per world, each arm's savings against
Standard (with and without its audits' steps), its audited false-stop rates, the verdict on the
acceptance target, and which part of each saving each level gives."""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import body_stoppers as bs
import numpy as np

from at_scale.arms import (
    ARMS,
    MAX_FALSE_STOPS,
    SEEDS,
    TARGETS,
    audited_twin,
    references,
)
from at_scale.grid import grid
from at_scale.rows import Row, points_of, read_rows
from gesp_evo.analysis.audit import wilson
from gesp_evo.analysis.stats import mann_whitney, median_iqr


def facts_of(row: Row) -> Any:
    """body_stoppers.py's ``RunFacts`` of a row (its audits as counts only: ``audits`` empty)."""
    return bs.RunFacts(seed=int(row["seed"]), bodies=int(row["bodies"]),
                       reeval=float(row["reeval"]) if row["reeval"] else math.nan,
                       best_rows=points_of(row["best_points"]), audits=[],
                       audit_steps=int(row["audit_steps"] or 0), wall=float(row["wall_s"]),
                       direction=row["direction"], halted=int(row["halted"]))


def audit_spent(row: Row, t: float) -> float:
    """The audit steps (body and inner) a run had spent by the time it had simulated ``t``
    steps."""
    return sum(max([v for c, v in points_of(row.get(col) or "") if c <= t], default=0.0)
               for col in ("audit_points", "inner_audit_points"))


def _ints(rows: Sequence[Row], col: str) -> int:
    return sum(int(r[col]) for r in rows if r.get(col))


def _rate(k: int, n: int) -> str:
    if n == 0:
        return "no audit with a best known"
    low, high = wilson(k, n)
    return f"{k / n:.1%} [{low:.1%}, {high:.1%}] ({k}/{n})"


def _savings(t_std: float, t: float) -> str:
    return f"{t_std / t:.2f}x" if math.isfinite(t) else "never (median seed)"


def arm_t(rs: Sequence[Row], target: float, budget: float
          ) -> tuple[list[float], float, float]:
    """Each run's steps to ``target`` (inf: never), their median (never = infinite), and the
    median with each run's audit steps spent by then added."""
    ts = [bs.steps_to(facts_of(r), target, budget) for r in rs]
    t_aud = [t + audit_spent(r, t) if math.isfinite(t) else t for t, r in zip(ts, rs, strict=True)]
    return ts, bs.median_with_inf(ts), bs.median_with_inf(t_aud)


def false_stops(arm: str, by: dict[str, list[Row]]) -> list[tuple[str, str | None, int, int]]:
    """Per level the arm stops at, ``(level, the arm whose audits count, false stops, audits
    with a best known)``: its body audits (an arm that halts bodies and audits none: unaudited),
    and its inner stops' (its own inner audits, else its audited twin's; no arm and 0 audits:
    unaudited)."""
    rs = by.get(arm, [])
    out: list[tuple[str, str | None, int, int]] = []
    body = [r for r in rs if r.get("audits")]
    if body:
        out.append(("body", arm, _ints(body, "false_stops"), _ints(body, "audits_known")))
    elif _ints(rs, "halted"):
        out.append(("body", None, 0, 0))
    if ARMS.get(arm, (arm, {}))[0] != "standard":
        src = arm if any(r.get("inner_audits") for r in rs) else audited_twin(arm)
        inn = [r for r in by.get(src or "", []) if r.get("inner_audits")]
        out.append(("inner", src if inn else None, _ints(inn, "inner_false_stops"),
                    _ints(inn, "inner_audits_known")))
    return out


def _judged(arm: str, by: dict[str, list[Row]], got: float, goal: float) -> tuple[bool, str]:
    """Whether the arm meets every part of the target (its saving, each audited false-stop rate
    within ``MAX_FALSE_STOPS``, a best body not significantly worse than Standard's), and the
    words that say so."""
    parts, fails = [], [] if got >= goal else [f"the saving is short by a factor {goal / got:.2f}"]
    for level, src, k, n in false_stops(arm, by):
        if n == 0:
            parts.append(f"{level} stops unaudited")
            fails.append(f"its {level} stops are unaudited")
            continue
        col = "inner_audits" if level == "inner" else "audits"
        seeds = sum(1 for r in by[src or arm] if r.get(col))
        where = "" if src == arm else f", audited on the same run by {src}"
        parts.append(f"{level} false stops {_rate(k, n)}{where} over {seeds} seeds")
        if k / n > MAX_FALSE_STOPS:
            fails.append(f"its {level} false-stop rate is over {MAX_FALSE_STOPS:.0%}")
    mine = [facts_of(r).reeval for r in by[arm]]
    std = [facts_of(r).reeval for r in by["standard"]]
    p = mann_whitney(mine, std)
    sign = 1.0 if by[arm][0]["direction"] == "maximize" else -1.0
    worse = p < 0.05 and sign * (float(np.nanmedian(mine)) - float(np.nanmedian(std))) < 0
    parts.append(f"best body {np.nanmedian(mine):.3g} against Standard's {np.nanmedian(std):.3g} "
                 f"(p {p:.2g}{', worse' if worse else ''})")
    if worse:
        fails.append("its best body is significantly worse than Standard's")
    return not fails, "; ".join(parts) + (": met" if not fails else ": not met, " + ", ".join(fails))


def verdict(world_name: str, by: dict[str, list[Row]], target: float, t_std: float,
            budget: float) -> str:
    """The acceptance target of the world's compound savings and how far the best arm is: the
    largest saving, and the largest whose every audited false-stop rate is within the bound
    and whose best body is not significantly worse than Standard's (an audited twin is judged
    through the arm whose run it repeats, with that arm's seeds)."""
    goal = TARGETS[world_name]
    head = (f"Target: compound savings >= {goal:g}x, every audited false-stop rate <= "
            f"{MAX_FALSE_STOPS:.0%}, a best body not significantly worse than Standard's.")
    twins = {audited_twin(a) for a in by}  # their savings are the runs they repeat
    best = {k: arm_t(rs, target, budget)[1:] for k, rs in by.items()
            if k != "standard" and k not in twins}
    reach = {k: v for k, v in best.items() if math.isfinite(v[0])}
    if not reach:
        return f"{head} No arm's median seed reaches Standard's target yet."
    judged = {k: _judged(k, by, t_std / reach[k][0], goal) for k in reach}

    def said(k: str) -> str:
        t, t_a = reach[k]
        return f"{k}, {t_std / t:.2f}x ({t_std / t_a:.2f}x counting audit steps): {judged[k][1]}"

    top = min(reach, key=lambda a: reach[a][0])
    out = f"{head} Largest saving: {said(top)}."
    if not judged[top][0]:
        safe = [k for k in reach if all(n and k_ / n <= MAX_FALSE_STOPS
                                        for _, _, k_, n in false_stops(k, by))]
        out += (f" Largest with every rate audited and within: "
                f"{said(min(safe, key=lambda a: reach[a][0]))}." if safe else
                " No arm whose median seed reaches the target has every rate audited and within.")
    return out


#: the knobs a risk budget walks (the ladders' in gesp_evo.stopping.risk)
def levels(world_name: str, by: dict[str, list[Row]], target: float, t_std: float,
           budget: float) -> str:
    """Which part of each arm's saving each level gives: the ratio of its reference arm's median
    steps to the target over its own (Standard's is ``t_std``, as in the savings)."""
    med = {k: t_std if k == "standard" else arm_t(rs, target, budget)[1] for k, rs in by.items()}
    parts = []
    for k, ref in ((a, r) for a in ARMS if a in by for r in references(world_name, a)):
        if ref[0] not in by:
            continue
        a, b = med[ref[0]], med[k]
        r = ref[0]
        ratio = (f"{a / b:.2f}x" if math.isfinite(a) and math.isfinite(b) else
                 f"{r}'s median seed reaches the target, {k}'s does not" if math.isfinite(a) else
                 f"{k}'s median seed reaches the target, {r}'s does not" if math.isfinite(b) else
                 "neither's median seed reaches the target")
        parts.append(f"{ref[1]}, {k} against {r}: {ratio}")
    if not parts:
        return ""
    return ("Each level's part of the saving (the median steps to the target of the arm built on, "
            "over the arm's): " + "; ".join(parts) + ".")


def _regret(rows: Sequence[Row], prefix: str) -> str:
    """``mean / max`` regret over the rows' audits with a best known (``prefix`` ``inner_`` for
    the inner audits'); ``-`` when there are none, or when a row lacks its regret (a row
    committed before the column was)."""
    known = _ints(rows, f"{prefix}audits_known")
    if not known or any(not r.get(f"{prefix}regret_sum") for r in rows):
        return "-"
    return (f"{sum(float(r[f'{prefix}regret_sum']) for r in rows) / known:.3g} / "
            f"{max(float(r[f'{prefix}regret_max']) for r in rows if r[f'{prefix}regret_max']):.3g}")


def arm_line(arm: str, rs: Sequence[Row], std: Sequence[Row], target: float, t_std: float,
             budget: float, inner: bool) -> str:
    """One arm's line of the table (see the module docstring)."""
    fs = [facts_of(r) for r in rs]
    reeval = [f.reeval for f in fs]
    p = "-" if arm == "standard" else f"{mann_whitney(reeval, [facts_of(r).reeval for r in std]):.2g}"
    audited = [r for r in rs if r.get("audits")]
    rate = _rate(_ints(audited, "false_stops"), _ints(audited, "audits_known")) if audited else "-"
    regret = _regret(audited, "")
    a_steps = f"{np.median([f.audit_steps for f in fs]):,.0f}" if audited else "-"
    ts, t_med, t_aud = arm_t(rs, target, budget)
    t_med = t_std if arm == "standard" else t_med
    saving = "1x (by definition)" if arm == "standard" else _savings(t_std, t_med)
    saving_a = "1x (no audits)" if arm == "standard" else _savings(t_std, t_aud)
    cells = [arm, str(len(rs)), median_iqr([f.bodies * 1e6 / budget for f in fs], ".1f"),
             median_iqr(reeval, ".3g"), p, f"{sum(f.halted for f in fs)}/{sum(f.bodies for f in fs)}",
             rate, regret, a_steps]
    if inner:
        inn = [r for r in rs if r.get("inner_audits")]
        cells += [_rate(_ints(inn, "inner_false_stops"), _ints(inn, "inner_audits_known"))
                  if inn else "-", _regret(inn, "inner_"),
                  f"{np.median([int(r['inner_audit_steps']) for r in inn]):,.0f}" if inn else "-"]
    cells += [f"{np.median([f.wall for f in fs]):.0f}",
              f"{np.median([int(r['steps']) for r in rs]):,.0f}",
              f"{sum(map(math.isfinite, ts))}/{len(fs)}",
              "never" if not math.isfinite(t_med) else f"{t_med:,.0f}", saving, saving_a]
    return "| " + " | ".join(cells) + " |"


def table(world_name: str, rows: Sequence[Row], expected: dict[str, int] | None = None) -> str:
    """The markdown table of one world's rows (grouped by arm, in ``ARMS`` order, then any
    other); ``expected``: seeds per arm in the grid, for the line saying which cells are done."""
    w = bs.WORLDS[world_name]
    by: dict[str, list[Row]] = {}
    for r in sorted(rows, key=lambda r: int(r["seed"])):
        by.setdefault(r["arm"], []).append(r)
    keys = [k for k in ARMS if k in by] + sorted(k for k in by if k not in ARMS)
    if "standard" not in by:
        return f"### {world_name}: no Standard rows yet, nothing to compare with\n"
    budget = float(by["standard"][0]["budget"])
    std = by["standard"]
    target, t_std, never = bs.savings_target([facts_of(r) for r in std], budget)
    inner = any(r.get("inner_audits") for r in rows)
    done = ", ".join(f"{k} {len(by.get(k, []))}/{n}" for k, n in (expected or {}).items())
    head = ["arm", "seeds", "bodies / M steps", "best body, re-evaluated", "p vs standard",
            "halted bodies", "false-stop rate [95 % CI] (audits)", "regret mean / max",
            "audit steps / run"]
    head += ["inner false-stop rate [95 % CI] (audits)", "inner regret mean / max",
             "inner audit steps / run"] if inner else []
    head += ["wall s / run", "simulated steps / run", "reach target", "steps to target (median)",
             "compound savings", "savings counting audit steps"]
    label = {"2d": "2D"}.get(world_name, world_name)
    lines = [f"### At scale, {label}: {len(std)} Standard seeds, {budget:,.0f} simulated {w.unit} per "
             f"run, {w.inner} inner evaluations per body, (mu + lambda) = ({w.mu} + {w.lam})", ""]
    if done:
        lines += [f"Cells done (rows / grid): {done}.", ""]
    lines += [f"Target of the compound savings: Standard's final median best body, f = "
              f"{target:.4g} (training fitness). T_standard = {t_std:,.0f} {w.unit}: the median "
              f"over Standard's seeds of the steps to it, {never} of {len(std)} never reaching "
              f"it, counted as the budget. Savings = T_standard / the arm's median T (never = "
              f"infinite); counting audit steps, each run's T has its audit steps spent by then "
              f"added.", "", "| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    lines += [arm_line(k, by[k], std, target, t_std, budget, inner) for k in keys]
    lines += ["", verdict(world_name, by, target, t_std, budget)]
    part = levels(world_name, by, target, t_std, budget)
    lines += ["", part] if part else []
    return "\n".join(lines) + "\n"


def tables_of(worlds: Sequence[str], results: Path, extra: dict[str, Any]) -> str:
    """Each world's table of the rows in ``results`` that are current (a row whose digest is no
    cell's config now is stale and left out), as docs/benchmarks.md holds them."""
    out = []
    for wn in worlds:
        cells = grid([wn], list(ARMS), extra=extra)
        rows = read_rows(results / f"{wn}.csv")
        current = {(c.arm, c.seed, c.digest) for c in cells}
        valid = [r for r in rows if (r["arm"], int(r["seed"]), r["digest"]) in current]
        out.append(table(wn, valid, {a: SEEDS[wn] for a in ARMS}))
    return "\n".join(out)


#: the lines around the tables in a markdown file that ``--into`` rewrites (docs/benchmarks.md)
MARKS = ("<!-- stoppers_at_scale --table: from here -->", "<!-- stoppers_at_scale --table: to here -->")


def splice(path: Path, text: str) -> None:
    """Replace what lies between ``MARKS`` in ``path`` with ``text`` (the file left as it was
    when it has not both marks, once each, in order)."""
    doc = path.read_text()
    start, end = (doc.find(m) for m in MARKS)
    if start < 0 or end < start or any(doc.count(m) != 1 for m in MARKS):
        raise SystemExit(f"--into {path}: it needs the lines {MARKS[0]!r} and {MARKS[1]!r}, "
                         "once each and in that order")
    head, tail = doc[:start + len(MARKS[0])], doc[end:]
    path.write_text(f"{head}\n\n{text.strip()}\n\n{tail}")


