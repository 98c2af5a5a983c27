"""The driver's one view of a suite running on a Ray cluster: cells done / running / queued,
and per node the cells it finished and the ones it runs now. Also where a cell's failure
becomes the driver's: a user error in a cell is re-raised as one line naming the cell."""

from __future__ import annotations

import logging
from collections import Counter
from typing import Any

from gesp_evo.errors import ClusterError, GespEvoError

log = logging.getLogger(__name__)

#: Seconds between two refreshes of the display (and looks for finished cells).
REFRESH_SECONDS = 0.5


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


def _result(ray: Any, ref: Any, name: str) -> str:
    """A finished cell's one-line summary; its failure as the driver's error."""
    from gesp_evo.experiment.cluster import MAX_RETRIES

    lost = tuple(getattr(ray.exceptions, n) for n in
                 ("NodeDiedError", "WorkerCrashedError", "OwnerDiedError")
                 if hasattr(ray.exceptions, n))
    try:
        return str(ray.get(ref)[1])
    except ray.exceptions.RayTaskError as exc:
        cause = getattr(exc, "cause", None)
        if isinstance(cause, GespEvoError):  # the cell's own misuse, named after the cell
            raise type(cause)(f"{name}: {cause}") from None
        raise
    except lost:
        raise ClusterError(f"{name}: its node or worker was lost {MAX_RETRIES + 1} times; the same "
                        "command again resumes it from its last shipped checkpoint") from None


def watch(ray: Any, refs: dict[Any, str], gatherer: Any, suite: str, total: int, skipped: int,
          progress: bool) -> None:
    """Wait for every cell in ``refs`` (Ray reference -> cell name), keeping the display."""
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
                    msg = f"{refs[ref]}: {_result(ray, ref, refs[ref])}"
                    live.console.print(msg) if progress else log.info("%s", msg)
                if set(running.values()) - set(names):
                    names = node_names(ray)
                live.update(Text(render(suite, total, skipped, running, done, names)))
        except BaseException:
            for ref in pending:
                ray.cancel(ref)
            raise
