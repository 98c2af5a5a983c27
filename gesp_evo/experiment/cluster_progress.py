"""The driver's one view of a suite running on a Ray cluster: cells done / running / queued,
and per node the cells it finished and the ones it runs now. Also where a cell's failure
becomes the driver's: a user error in a cell is re-raised as one line naming the cell, and a
cell whose node cannot use the shared directory is submitted again, to another node."""

from __future__ import annotations

import logging
from collections import Counter
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from gesp_evo.errors import ClusterError, GespEvoError

log = logging.getLogger(__name__)

#: Seconds between two refreshes of the display (and looks for finished cells).
REFRESH_SECONDS = 0.5


@dataclass(frozen=True)
class CellEnd:
    """What a cell's Ray task returns: its one-line summary, the node it ran on, and whether it
    did not run the cell because that node cannot use the shared directory
    (``lacks_shared_dir``: submit it again elsewhere) or because a newer attempt took it over
    (``stale``)."""

    name: str
    summary: str
    node: str
    lacks_shared_dir: bool = False
    stale: bool = False


def render(suite: str, total: int, skipped: int, running: dict[str, str], done: dict[str, str],
           names: dict[str, str]) -> str:
    """The display's text. ``running``/``done`` map a cell to the id of its node; ``skipped``
    cells were finished before this driver started."""
    n_done = skipped + len(done)
    queued = total - n_done - len(running)
    lines = [f"{suite}: {n_done} done, {len(running)} running, {queued} queued (of {total})"]
    finished = Counter(done.values())
    for node in sorted(set(running.values()) | set(finished)):
        cells = sorted(c for c, n in running.items() if n == node)
        now = ", ".join(cells) if cells else "idle"
        lines.append(f"  node {names.get(node, node[:8])}: {finished[node]} done; running: {now}")
    return "\n".join(lines)


def node_names(ray: Any) -> dict[str, str]:
    """Node id -> 'ADDRESS id-prefix' (nodes of one machine share an address)."""
    return {n["NodeID"]: f"{n['NodeManagerAddress']} {n['NodeID'][:8]}" for n in ray.nodes()}


def _result(ray: Any, ref: Any, name: str, retries: int) -> CellEnd:
    """A finished cell's end; its failure as the driver's error."""
    lost = tuple(getattr(ray.exceptions, n) for n in
                 ("NodeDiedError", "WorkerCrashedError", "OwnerDiedError")
                 if hasattr(ray.exceptions, n))
    try:
        end = ray.get(ref)
    except ray.exceptions.RayTaskError as exc:
        cause = getattr(exc, "cause", None)
        if isinstance(cause, GespEvoError):  # the cell's own misuse, named after the cell
            raise type(cause)(f"{name}: {cause}") from None
        raise
    except lost:
        raise ClusterError(f"{name}: its node or worker was lost {retries + 1} times; the same "
                           "command again resumes it from its last shipped checkpoint") from None
    assert isinstance(end, CellEnd)
    return end


def watch(ray: Any, refs: dict[Any, str], gatherer: Any, suite: str, total: int, skipped: int,
          progress: bool, *, retries: int, resubmit: Callable[[str, str], Any]) -> None:
    """Wait for every cell in ``refs`` (Ray reference -> cell name), keeping the display; a
    cell whose node could not use the shared directory goes to ``resubmit(cell, that node)``
    (it returns the new reference)."""
    from rich.console import Console
    from rich.live import Live
    from rich.text import Text

    console = Console(stderr=True, quiet=not progress)
    pending = list(refs)
    seen = 0
    names = node_names(ray)
    with Live(Text(render(suite, total, skipped, {}, {}, names)), console=console,
              refresh_per_second=2) as live:
        try:
            while pending:
                ready, pending = ray.wait(pending, num_returns=len(pending),
                                          timeout=REFRESH_SECONDS)
                running, done, events = ray.get(gatherer.state.remote())
                for line in events[seen:]:
                    live.console.print(line) if progress else log.info("%s", line)
                seen = len(events)
                for ref in ready:
                    end = _result(ray, ref, refs[ref], retries)
                    if end.lacks_shared_dir:  # its event says why; another node runs it
                        again = resubmit(end.name, end.node)
                        refs[again] = end.name
                        pending.append(again)
                        continue
                    if not end.stale:  # a stale attempt's event is already in the log
                        msg = f"{end.name}: {end.summary}"
                        live.console.print(msg) if progress else log.info("%s", msg)
                if set(running.values()) - set(names):
                    names = node_names(ray)
                live.update(Text(render(suite, total, skipped, running, done, names)))
        except BaseException:
            for ref in pending:
                ray.cancel(ref)
            raise
