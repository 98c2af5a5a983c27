"""The grid's cells: (world, arm, seed) with its config, whether its row is done, pending or
stale, running the pending ones (resumable, a row appended as each finishes, progress shown),
re-running one to verify its committed row, and filling a column added to the rows later from
the cells' stores (``backfill``)."""

from __future__ import annotations

import dataclasses
import multiprocessing as mp
import shutil
import sqlite3
import tempfile
import threading
import time
from collections.abc import Callable, Sequence
from concurrent.futures import Future, ProcessPoolExecutor, as_completed
from pathlib import Path
from typing import Any

from at_scale import HERE
from at_scale.arms import SEEDS, cell_config, digest
from at_scale.rows import (
    ADDED,
    COLUMNS,
    Row,
    append_row,
    compare,
    header_of,
    provenance,
    read_rows,
    row_from_store,
    write_rows,
)
from gesp_evo.errors import GespEvoError
from gesp_evo.experiment.cells import run_cell
from gesp_evo.experiment.config import validate_experiment
from gesp_evo.experiment.store import DB_NAME

DEFAULT_WORK = Path.home() / ".cache" / "gesp-evo-bench" / "stoppers_at_scale"
#: committed (the repository ignores every ``results/`` directory, so not benchmarks/results)
DEFAULT_RESULTS = HERE / "rows" / "stoppers_at_scale"


@dataclasses.dataclass(frozen=True)
class Cell:
    """One cell of the grid and its config."""

    world: str
    arm: str
    seed: int
    raw: dict[str, Any]

    @property
    def digest(self) -> str:
        return digest(self.raw)

    @property
    def name(self) -> str:
        return f"{self.world}__{self.arm}__seed{self.seed}"


def grid(worlds: Sequence[str], arms: Sequence[str], seeds: dict[str, int] | None = None,
         extra: dict[str, Any] | None = None) -> list[Cell]:
    """The cells, arm by arm, the worlds alternating, seeds ascending."""
    n = seeds or SEEDS
    return [Cell(wn, arm, s, cell_config(wn, arm, s, extra))
            for arm in arms for wn in worlds for s in range(n[wn])]


def status(cell: Cell, rows: Sequence[Row]) -> str:
    """``done`` (a row for the cell's digest), ``stale`` (a row for another config) or
    ``pending``."""
    mine = [r for r in rows if r["arm"] == cell.arm and int(r["seed"]) == cell.seed]
    if any(r["digest"] == cell.digest for r in mine):
        return "done"
    return "stale" if mine else "pending"


def run_one(cell: Cell, out: Path, origin: tuple[str, str]) -> Row:
    """Run (or resume) the cell into ``out`` and return its row; a store that cannot be resumed
    is deleted and the cell begun anew."""
    try:
        run_cell(cell.name, cell.raw, {"arm": cell.arm}, str(out), False)
    except GespEvoError as exc:
        if not (out / DB_NAME).is_file():
            raise
        print(f"{cell.name}: its store does not resume ({exc}); recreating it", flush=True)
        shutil.rmtree(out)
        run_cell(cell.name, cell.raw, {"arm": cell.arm}, str(out), False)
    return row_of(cell, out, origin)


def row_of(cell: Cell, out: Path, origin: tuple[str, str]) -> Row:
    """The row of the cell whose finished store is in ``out``."""
    audited = (cell.raw.get("nested") or {}).get("audit") is not None
    return row_from_store(out, cell.arm, cell.seed, cell.digest,
                          int(cell.raw["budget"]["steps"]), audited, origin)


def scratch(work: Path, cell: Cell) -> Path:
    return work / cell.world / f"{cell.arm}__seed{cell.seed}__{cell.digest[:8]}"


def _bodies_so_far(out: Path) -> str:
    """How far a running cell is, read from its store without writing to it."""
    try:
        conn = sqlite3.connect(f"file:{out / DB_NAME}?mode=ro", uri=True, timeout=1)
        try:
            n = conn.execute("SELECT COUNT(*) FROM bodies").fetchone()[0]
        finally:
            conn.close()
        return f"{n} bodies"
    except sqlite3.Error:  # not created yet, or busy: progress only
        return "starting"


def _heartbeat(running: dict[str, tuple[float, Path]], stop: threading.Event,
               every: float) -> None:
    while not stop.wait(every):
        for name, (t0, out) in list(running.items()):
            print(f"  ... {name}: {time.time() - t0:.0f} s, {_bodies_so_far(out)}", flush=True)


def run_grid(cells: Sequence[Cell], results: Path, work: Path, jobs: int,
             heartbeat: float = 60.0) -> int:
    """Run every pending cell (``jobs`` at once, each serial inside), appending each one's row
    as it finishes; returns how many ran."""
    todo = []
    for c in cells:
        st = status(c, read_rows(results / f"{c.world}.csv"))
        if st == "stale":
            print(f"{c.name}: stale row (another config): not run; delete its line to rerun")
        elif st == "pending":
            todo.append(c)
    for c in todo:  # a bad config (an arm, a --set) fails here, before any cell runs
        validate_experiment(c.raw, c.name)
    print(f"{len(todo)} of {len(cells)} cells to run ({len(cells) - len(todo)} done or stale)",
          flush=True)
    origin, t_all = provenance(), time.time()
    running: dict[str, tuple[float, Path]] = {}
    stop = threading.Event()
    threading.Thread(target=_heartbeat, args=(running, stop, heartbeat), daemon=True).start()

    def finished(i: int, c: Cell, row: Row) -> None:
        append_row(results / f"{c.world}.csv", row)
        t0, _ = running.pop(c.name)
        print(f"[{i}/{len(todo)}] {c.name}: done in {time.time() - t0:.0f} s, {row['steps']} "
              f"steps, {row['bodies']} bodies (total {time.time() - t_all:.0f} s)", flush=True)

    try:
        if jobs == 1:
            for i, c in enumerate(todo, 1):
                running[c.name] = (time.time(), scratch(work, c))
                print(f"[{i}/{len(todo)}] {c.name}: running in {scratch(work, c)}", flush=True)
                finished(i, c, run_one(c, scratch(work, c), origin))
        else:
            _run_parallel(todo, work, jobs, origin, running, finished)
    finally:
        stop.set()
    return len(todo)


def _run_parallel(todo: Sequence[Cell], work: Path, jobs: int, origin: tuple[str, str],
                  running: dict[str, tuple[float, Path]], finished: Any) -> None:
    with ProcessPoolExecutor(jobs, mp_context=mp.get_context("spawn")) as pool:
        futures: dict[Future[Row], Cell] = {}
        for c in todo:
            running[c.name] = (time.time(), scratch(work, c))
            futures[pool.submit(run_one, c, scratch(work, c), origin)] = c
        for i, fut in enumerate(as_completed(futures), 1):
            finished(i, futures[fut], fut.result())


def verify(cell: Cell, results: Path, work: Path) -> list[str]:
    """Re-run ``cell`` into a fresh scratch directory and compare its row with the committed one
    (the differences; none: it agrees). Raises SystemExit when there is no row to compare."""
    old = [r for r in read_rows(results / f"{cell.world}.csv")
           if r["arm"] == cell.arm and int(r["seed"]) == cell.seed]
    if not old:
        raise SystemExit(f"{cell.name}: no committed row to verify against")
    work.mkdir(parents=True, exist_ok=True)
    out = Path(tempfile.mkdtemp(prefix=f"verify-{cell.world}-", dir=work))
    print(f"{cell.name}: re-running into {out}", flush=True)
    new = run_one(cell, out / "run", provenance())
    return compare(new, old[-1])



def backfill(cells: Sequence[Cell], results: Path, work: Path, jobs: int) -> list[str]:
    """Bring every results file of ``cells``' worlds to ``COLUMNS``: the columns a file lacks
    (``ADDED``) are derived for each current row from its cell's store in ``work``, a cell whose
    store is gone being run again into it (``jobs`` at once: it is recreated bit for bit from
    its config and seed). The re-derived row must equal the committed one in every column the
    file has (but the wall time and the provenance, which stay the committed row's): a row that
    does not is kept as it was and said. Each file is rewritten whole once its rows are
    derived; stale rows and rows with nothing to derive keep their values, the new columns
    empty. Prints what it does as it goes, and returns those lines."""
    said: list[str] = []

    def say(line: str) -> None:
        print(line, flush=True)
        said.append(line)

    for wn in sorted({c.world for c in cells}):
        path = results / f"{wn}.csv"
        if path.is_file():
            _backfill_file(path, [c for c in cells if c.world == wn], work, jobs, say)
    return said


def _backfill_file(path: Path, cells: Sequence[Cell], work: Path, jobs: int,
                   say: Callable[[str], None]) -> None:
    """``backfill`` of one world's results file, whose cells are ``cells``."""
    header, rows = header_of(path), read_rows(path)
    missing = [c for c in COLUMNS if c not in header]
    if not missing:
        say(f"{path}: has every column")
        return
    unknown = [c for c in missing if c not in ADDED]
    if unknown:
        raise SystemExit(f"{path}: lacks {', '.join(unknown)}, which no store-derived "
                         "backfill gives (rows.ADDED)")
    by_key = {(c.arm, c.seed, c.digest): c for c in cells}
    todo = [(i, by_key[(r["arm"], int(r["seed"]), r["digest"])]) for i, r in enumerate(rows)
            if (r["arm"], int(r["seed"]), r["digest"]) in by_key
            and any(r.get(ADDED[c]) for c in missing)]
    gone = [c for _, c in todo if not (scratch(work, c) / DB_NAME).is_file()]
    say(f"{path.stem}: {len(missing)} columns to add, {len(todo)} rows to derive them for, "
        f"{len(gone)} of their stores to recreate")
    origin = provenance()
    if gone:
        _run_parallel(gone, work, max(1, jobs), origin, {}, lambda i, c, _row: print(
            f"[{i}/{len(gone)}] {c.name}: store recreated", flush=True))
    for i, c in todo:
        new, old = row_of(c, scratch(work, c), origin), rows[i]
        diffs = [d for d in compare(new, old) if d.split(":")[0] in header]
        if diffs:
            say(f"{c.name}: kept as committed, its store differs: " + "; ".join(diffs))
            continue
        rows[i] = {**old, **{k: new.get(k, "") for k in missing}}
    write_rows(path, rows)
    say(f"{path}: rewritten with {len(COLUMNS)} columns")


def cells_text(cells: Sequence[Cell], results: Path) -> str:
    lines, counts = [], {"done": 0, "pending": 0, "stale": 0}
    rows = {wn: read_rows(results / f"{wn}.csv") for wn in {c.world for c in cells}}
    for c in cells:
        st = status(c, rows[c.world])
        counts[st] += 1
        lines.append(f"{c.world:6} {c.arm:18} seed {c.seed}  {st}  {c.digest}")
    return "\n".join(lines + [", ".join(f"{v} {k}" for k, v in counts.items())])


