"""The stoppers-at-scale grid (benchmarks/at_scale): its pure parts (rows, savings from rows,
skipping, verification) and one tiny real cell run through the same code path."""

from __future__ import annotations

import importlib.util
import math
import shutil
import sys
from pathlib import Path
from typing import Any

import pytest
import yaml

from gesp_evo.experiment.config import validate_experiment

ROOT = Path(__file__).resolve().parents[1]


def _bench() -> Any:
    """The command-line script, loaded from its file (benchmarks/ is no package); loading it puts
    benchmarks/ on the path, so its package ``at_scale`` and the sibling ``body_stoppers`` import."""
    path = ROOT / "benchmarks" / "stoppers_at_scale.py"
    spec = importlib.util.spec_from_file_location("stoppers_at_scale", path)
    assert spec is not None and spec.loader is not None
    mod = importlib.util.module_from_spec(spec)
    sys.modules["stoppers_at_scale"] = mod
    spec.loader.exec_module(mod)
    return mod


bench = _bench()
arms = importlib.import_module("at_scale.arms")
rows = importlib.import_module("at_scale.rows")
cell_grid = importlib.import_module("at_scale.grid")
tables = importlib.import_module("at_scale.tables")
bs = importlib.import_module("body_stoppers")

#: a tiny 2D world: 8 inner evaluations of 200 frames, 6 000 frames per run
TINY = {"task.t_max": 200, "task.reeval_t_max": 200, "budget.steps": 6000,
        "nested.budget.evaluations": 8, "nested.learner.popsize": 4}


def _row(arm: str, seed: int, points: str, **kw: str) -> dict[str, str]:
    row = {c: "" for c in rows.COLUMNS}
    row.update(arm=arm, seed=str(seed), digest="d", budget="1000", direction="maximize",
               bodies="4", best="0", best_points=points, reeval="1.0", halted="0",
               steps="1100", wall_s="2.0", commit="c", version="v")
    row.update(kw)
    return row


def test_a_row_reads_back_exactly_and_the_file_gets_one_line_per_row(tmp_path: Path) -> None:
    path = tmp_path / "r" / "2d.csv"
    pts = [(1461, 5.203802288126877), (2860, 0.1 + 0.2), (3000, -1e-300)]
    a = _row("standard", 0, rows.points_text(pts), best=rows._num(0.1 + 0.2))
    b = _row("inner+rungs", 3, "", audits="2", audit_points="8159:1339", regret_sum="")
    rows.append_row(path, a)
    rows.append_row(path, b)
    assert rows.read_rows(path) == [a, b]
    assert path.read_text().splitlines()[0] == ",".join(rows.COLUMNS)
    assert len(path.read_text().splitlines()) == 3
    assert rows.points_of(rows.read_rows(path)[0]["best_points"]) == pts
    assert not list(path.parent.glob("*.tmp"))


def test_savings_from_rows_count_standards_never_as_the_budget_and_an_arms_as_infinite() -> None:
    # Standard's bests at the budget: 4, 6, 10 -> target 6; T: never (1000, the budget), 600, 300
    std = [_row("standard", 0, "100:2.0;900:4.0"), _row("standard", 1, "600:6.0"),
           _row("standard", 2, "300:7.0;800:10.0")]
    target, t_std, never = bs.savings_target([tables.facts_of(r) for r in std], 1000.0)
    assert (target, t_std, never) == (6.0, 600.0, 1)
    # the arm reaches 6 at 100 and 200, one seed never (the third reaches it after the budget)
    arm = [_row("x", 0, "100:6.5", audits="1", audits_known="1", false_stops="0",
                regret_sum="0.0", regret_max="0.0", audit_steps="500",
                audit_points="50:100;150:500"),
           _row("x", 1, "200:9.0", audits="1", audits_known="1", false_stops="1",
                regret_sum="0.5", regret_max="0.5", audit_steps="100", audit_points="100:100"),
           _row("x", 2, "1200:9.0", audits="0", audits_known="0", false_stops="0",
                regret_sum="0.0", regret_max="", audit_steps="0")]
    text = tables.table("2d", std + arm)
    line = next(s for s in text.splitlines() if s.startswith("| x |"))
    cells = [c.strip() for c in line.strip("|").split("|")]
    # T = 100, 200, never -> median 200 -> 600 / 200; with audits: 100 + 100, 200 + 100 -> 200
    # and 300, never -> 300 -> 600 / 300
    assert cells[-4:] == ["2/3", "200", "3.00x", "2.00x"]
    assert cells[6] == "50.0% [9.5%, 90.5%] (1/2)"
    assert cells[7] == "0.25 / 0.5"
    assert "f = 6 " in text and "T_standard = 600 frames" in text and "1 of 3 never" in text
    assert text.endswith(
        "Target: compound savings >= 10x, every audited false-stop rate <= 5%, a best body not "
        "significantly worse than Standard's. Largest saving: x, 3.00x (2.00x counting audit "
        "steps): body false stops 50.0% [9.5%, 90.5%] (1/2) over 3 seeds; inner stops "
        "unaudited; best body 1 against Standard's 1 (p 1): not met, the saving is short by a "
        "factor 3.33, its body false-stop rate is over 5%, its inner stops are unaudited. No arm "
        "whose median seed reaches the target has every rate audited and within.\n")
    # half of the seeds never: no finite T
    never = [_row("y", s, "1200:9.0") for s in range(2)] + [_row("y", 2, "100:9.0")]
    line = next(s for s in tables.table("2d", std + never).splitlines() if s.startswith("| y |"))
    assert "| never | never (median seed) | never (median seed) |" in line


def test_the_verdict_needs_every_part_and_counts_an_audited_twins_audits() -> None:
    """The largest saving fails on its audited twin's inner false stops and on its best body;
    the largest arm with every rate within (inheritance alone, which stops nothing) is named;
    the twin's own saving (fewer seeds of the same runs) is not a candidate."""
    std = [_row("standard", 0, "100:2.0;900:4.0"), _row("standard", 1, "600:6.0"),
           _row("standard", 2, "300:7.0;800:10.0")]  # target 6, T_standard 600
    inner = [_row("gesp_simple", s, "100:6.0", reeval="0.5") for s in range(3)]
    twin = [_row("gesp_simple+audit", s, "50:6.0", inner_audits="5", inner_audits_known="5",
                 inner_false_stops=str(s + 1), inner_regret_sum=str(0.5 * (s + 1)),
                 inner_regret_max=str(0.3 * (s + 1)), inner_audit_steps="10") for s in range(2)]
    inherit = [_row("standard+inherit", s, "300:6.0") for s in range(3)]
    assert arms.audited_twin("gesp_simple") == "gesp_simple+audit"
    assert arms.audited_twin("best+inherit") == "best+inherit+audit"
    assert arms.audited_twin("gesp_simple+risk") is None
    halting = {"inner+rungs": [_row("inner+rungs", 0, "100:6.0", halted="3")]}
    assert tables.false_stops("inner+rungs", halting) == [("body", None, 0, 0), ("inner", None, 0, 0)]
    lines = tables.table("2d", std + inner + twin + inherit).splitlines()
    cells = {s.split("|")[1].strip(): [c.strip() for c in s.strip("|").split("|")]
             for s in lines if s.startswith("| ")}
    # the inner columns: rate, regret (mean over the 10 audits with a best known / max), steps
    assert cells["gesp_simple+audit"][9:12] == ["30.0% [10.8%, 60.3%] (3/10)", "0.15 / 0.6", "10"]
    assert cells["gesp_simple"][9:12] == ["-", "-", "-"]
    text = lines[-3]
    assert text == (
        "Target: compound savings >= 10x, every audited false-stop rate <= 5%, a best body not "
        "significantly worse than Standard's. Largest saving: gesp_simple, 6.00x (6.00x counting "
        "audit steps): inner false stops 30.0% [10.8%, 60.3%] (3/10), audited on the same run by "
        "gesp_simple+audit over 2 seeds; best body 0.5 against Standard's 1 (p 0.047, worse): not "
        "met, the saving is short by a factor 1.67, its inner false-stop rate is over 5%, its "
        "best body is significantly worse than Standard's. Largest with every rate audited and "
        "within: standard+inherit, 2.00x (2.00x counting audit steps): best body 1 against "
        "Standard's 1 (p 1): not met, the saving is short by a factor 5.00.")


def test_each_levels_part_is_the_ratio_to_the_arm_it_builds_on() -> None:
    std = [_row("standard", 0, "100:2.0;900:4.0"), _row("standard", 1, "600:6.0"),
           _row("standard", 2, "300:7.0;800:10.0")]  # target 6, T_standard 600
    inner = [_row("gesp_simple", s, f"{t}:6.0") for s, t in enumerate((100, 200, 300))]
    body = [_row("inner+percentile", s, f"{t}:6.0") for s, t in enumerate((40, 50, 60))]
    risk = [_row("gesp_simple+risk", s, "2000:6.0") for s in range(3)]  # never within 1000
    text = tables.table("2d", std + inner + body + risk)
    assert text.splitlines()[-1] == (
        "Each level's part of the saving (the median steps to the target of the arm built on, "
        "over the arm's): the inner level, gesp_simple against standard: 3.00x; the body "
        "stopper over the inner GESP alone, inner+percentile against gesp_simple: 4.00x; the "
        "risk budget over the fixed knob, gesp_simple+risk against gesp_simple: gesp_simple's "
        "median seed reaches the target, gesp_simple+risk's does not.")
    assert arms.reference_arm("arena", "best+inherit") == ("inner+rungs", "init: inherit")
    assert arms.reference_arm("2d", "gesp_simple+audit") is None  # the same run, plus audits
    assert arms.reference_arm("2d", "best+inherit+audit") is None
    assert arms.reference_arm("2d", "standard+inherit") == ("standard", "init: inherit")
    assert arms.references("2d", "best+inherit") == [
        ("gesp_simple", "init: inherit"), ("standard+inherit", "the stoppers under init: inherit")]
    assert arms.references("2d", "standard+inherit") == [("standard", "init: inherit")]
    assert arms.references("2d", "best+inherit+audit") == []  # best+inherit's run, audited
    assert arms.references("2d", "gesp_paper+risk+inherit") == [
        ("gesp_paper+risk", "init: inherit"),
        ("standard+inherit", "the stoppers under init: inherit")]
    # an arm that differs from another only in where its walk starts is set against it
    assert arms.references("2d", "gesp_paper+risk+inherit+from0.5") == [
        ("gesp_paper+risk+inherit", "the walk's start at grace_fraction 0.5"),
        ("standard+inherit", "the stoppers under init: inherit")]
    assert arms.reference_arm("2d", "gesp_simple+risk+safe") == (
        "gesp_simple+risk", "the walk's start at grace_fraction 0.9")
    assert arms.start_knob("gesp_paper+risk") is None  # from the ladder's own start


def test_audit_steps_spent_by_a_point_of_the_run() -> None:
    row = _row("x", 0, "", audit_points="50:100;150:500")
    assert [tables.audit_spent(row, t) for t in (49, 50, 149, 150, 10**9)] == [0, 100, 100, 500, 500]


def test_a_cell_with_a_row_for_its_digest_is_done_another_digest_is_stale(tmp_path: Path,
                                                                          monkeypatch: Any) -> None:
    cells = cell_grid.grid(["2d"], ["standard"], {"2d": 3})
    given = [_row("standard", 0, "", digest=cells[0].digest), _row("standard", 1, "", digest="x")]
    assert [cell_grid.status(c, given) for c in cells] == ["done", "stale", "pending"]
    rows.append_row(tmp_path / "2d.csv", given[0])
    rows.append_row(tmp_path / "2d.csv", given[1])
    ran: list[str] = []
    monkeypatch.setattr(cell_grid, "run_one",
                        lambda c, out, origin: ran.append(c.name) or _row("standard", c.seed, "",
                                                                          digest=c.digest))
    assert cell_grid.run_grid(cells, tmp_path, tmp_path / "work", jobs=1) == 1
    assert ran == ["2d__standard__seed2"]
    assert [r["seed"] for r in rows.read_rows(tmp_path / "2d.csv")] == ["0", "1", "2"]


def test_verification_compares_every_column_but_the_wall_time_and_the_provenance() -> None:
    old = _row("standard", 0, "100:2.0")
    new = dict(old, wall_s="99.0", commit="other", version="0.2")
    assert rows.compare(new, old) == []
    new["best_points"] = "100:2.5"
    assert rows.compare(new, old) == ["best_points: committed '100:2.0', re-run '100:2.5'"]


def test_the_worlds_are_the_configs_episode_lengths_with_25_standard_bodies_per_run() -> None:
    for name, t_max in (("2d", 4800), ("arena", 300)):
        w = arms.world(name)
        base = yaml.safe_load((ROOT / w.base).read_text())
        assert w.t_max == base["task"]["t_max"] == t_max and w.task == {}
        assert w.steps >= 25 * w.inner * w.t_max
    assert (arms.world("2d").steps, arms.world("arena").steps) == (3_000_000, 150_000)
    raw = arms.cell_config("2d", "best+inherit", 3)
    assert raw["nested"]["init"] == "inherit" and raw["stopper"]["rule"] == "simple"
    assert raw["seed"] == 3 and raw["budget"]["steps"] == 3_000_000
    assert raw["task"]["t_max"] == 4800 and raw["task"]["reeval_t_max"] == 10000
    # the compound arms' inner GESP is the simple rule in both worlds
    assert arms.cell_config("2d", "inner+percentile", 0)["stopper"] == {
        "type": "gesp", "t_grace": 130, "rule": "simple"}
    rungs = arms.cell_config("arena", "inner+rungs", 0)
    assert rungs["nested"]["audit"] == {"every": 4}
    assert rungs["nested"]["body_stopper"] == {"type": "rungs", "min_resource": 10, "eta": 3}


@pytest.mark.slow
def test_a_tiny_real_cell_writes_its_row_is_skipped_on_rerun_and_verifies(tmp_path: Path,
                                                                         capsys: Any) -> None:
    args = ["--world", "2d", "--arms", "inner+rungs", "--seeds", "1", "--work",
            str(tmp_path / "work"), "--results", str(tmp_path / "res")]
    args += [a for k, v in TINY.items() for a in ("--set", f"{k}={v}")]
    assert bench.main(args) == 0
    path = tmp_path / "res" / "2d.csv"
    (row,) = rows.read_rows(path)
    assert (row["arm"], row["seed"], row["budget"]) == ("inner+rungs", "0", "6000")
    assert int(row["bodies"]) >= 1 and row["audits"] != "" and row["inner_audits"] == ""
    before = path.read_text()
    assert bench.main(args) == 0
    assert "0 of 1 cells to run" in capsys.readouterr().out
    assert path.read_text() == before
    verify = args[:2] + ["--verify", "inner+rungs", "0"] + args[6:]
    assert bench.main(verify) == 0
    assert "equals the committed one" in capsys.readouterr().out
    assert math.isfinite(float(row["best"]))


@pytest.mark.slow
def test_backfill_derives_new_columns_from_the_stores_and_recreates_a_gone_one(tmp_path: Path,
                                                                               capsys: Any) -> None:
    """A rows file from before the inner regret columns: ``--backfill`` fills them from each
    cell's store, recreates a store that is gone from its config and seed, keeps a row its store
    disagrees with as committed, and gives the file the script's columns."""
    args = ["--world", "2d", "--arms", "gesp_simple+audit", "--seeds", "2", "--work",
            str(tmp_path / "work"), "--results", str(tmp_path / "res")]
    args += [a for k, v in {**TINY, "nested.inner_audit.every": 1}.items()
             for a in ("--set", f"{k}={v}")]
    assert bench.main(args) == 0
    path = tmp_path / "res" / "2d.csv"
    full = rows.read_rows(path)
    assert all(int(r["inner_audits_known"]) > 0 and r["inner_regret_max"] for r in full)
    assert float(full[0]["inner_regret_sum"]) >= float(full[0]["inner_regret_max"]) >= 0

    def write_old(rs: list[dict[str, str]]) -> None:  # the file as committed before the columns
        old = [c for c in rows.COLUMNS if c not in rows.ADDED]
        path.write_text(",".join(old) + "\n" + "".join(",".join(r[c] for c in old) + "\n"
                                                       for r in rs))

    write_old(full)
    with pytest.raises(SystemExit, match="--backfill brings it to the script's columns"):
        rows.append_row(path, full[0])
    (store,) = (tmp_path / "work" / "2d").glob("gesp_simple+audit__seed1__*")
    shutil.rmtree(store)  # seed 1's store is gone: recreated from its config and seed
    capsys.readouterr()
    assert bench.main(args[:2] + ["--backfill"] + args[2:]) == 0
    out = capsys.readouterr().out
    assert "2d: 2 columns to add, 2 rows to derive them for, 1 of their stores to recreate" in out
    assert path.read_text().splitlines()[0] == ",".join(rows.COLUMNS)
    assert rows.read_rows(path) == full
    # a committed row its store disagrees with is kept as it was, and said
    write_old([dict(full[0], bodies="999"), full[1]])
    assert bench.main(args[:2] + ["--backfill"] + args[2:]) == 0
    assert "its store differs: bodies: committed '999'" in capsys.readouterr().out
    kept, filled = rows.read_rows(path)
    assert kept["bodies"] == "999" and kept["inner_regret_sum"] == "" and filled == full[1]


def test_an_arm_is_one_line_of_overrides_and_drop_removes_a_key(monkeypatch: Any) -> None:
    before = {c.name: c.digest for c in cell_grid.grid(["2d", "arena"], list(arms.ARMS))}
    monkeypatch.setitem(arms.ARMS, "inner+percentile+risk10", (
        "inner+percentile", {"nested.body_stopper.q": arms.DROP, "nested.body_stopper.risk": 0.1}))
    raw = arms.cell_config("arena", "inner+percentile+risk10", 1)
    assert raw["nested"]["body_stopper"] == {"type": "percentile", "startup": 5, "warmup": 5,
                                             "risk": 0.1}
    validate_experiment(raw, "risk arm")
    after = {c.name: c.digest for c in cell_grid.grid(["2d", "arena"], list(arms.ARMS))}
    assert {k: v for k, v in after.items() if "risk10" not in k} == before
    assert arms.cell_config("arena", "inner+percentile", 1)["nested"]["body_stopper"]["q"] == 25


def test_a_row_is_not_appended_to_a_file_with_other_columns(tmp_path: Path) -> None:
    path = tmp_path / "2d.csv"
    path.write_text("arm,seed\nstandard,0\n")
    with pytest.raises(SystemExit, match="its columns are not this script's"):
        rows.append_row(path, _row("standard", 1, ""))
    assert path.read_text() == "arm,seed\nstandard,0\n"


def test_the_tables_go_between_the_marks_and_only_there(tmp_path: Path) -> None:
    doc = tmp_path / "b.md"
    doc.write_text(f"intro\n{tables.MARKS[0]}\nold table\n{tables.MARKS[1]}\n\nafter\n")
    tables.splice(doc, "new table\n")
    tables.splice(doc, "newer table\n")  # a second sitting replaces, never stacks
    assert doc.read_text() == f"intro\n{tables.MARKS[0]}\n\nnewer table\n\n{tables.MARKS[1]}\n\nafter\n"
    doc.write_text(f"{tables.MARKS[1]}\n{tables.MARKS[0]}\n")
    with pytest.raises(SystemExit, match="once each and in that order"):
        tables.splice(doc, "x")
    assert doc.read_text() == f"{tables.MARKS[1]}\n{tables.MARKS[0]}\n"


def test_the_docs_tables_are_the_committed_rows_tables(tmp_path: Path) -> None:
    """docs/benchmarks.md's grid tables are what ``--table --into`` makes of the committed rows:
    rows committed without the tables (or tables edited by hand) fail here."""
    docs = ROOT / "docs" / "benchmarks.md"
    copy = tmp_path / "benchmarks.md"
    copy.write_text(docs.read_text())
    tables.splice(copy, tables.tables_of(["2d", "arena"], cell_grid.DEFAULT_RESULTS, {}))
    assert copy.read_text() == docs.read_text(), (
        "run: python benchmarks/stoppers_at_scale.py --table --into docs/benchmarks.md")
