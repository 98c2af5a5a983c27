"""Test-only fault injection: make a world raise, or kill the process running it, on demand.

Nothing a user sets: the hook reads the ``GESP_EVO_TEST_FAULTS`` environment variable (JSON),
which worker processes inherit, so a test can break an evaluation in any world (gym, 2D,
arena) and under any executor without a special build or a config flag. Unset, the hook is
one dictionary lookup per evaluation. Keys (all optional):

``raise_every: k`` / ``raise_seeds: [seed, ...]``
    an evaluation whose environment seed is ``0 mod k`` (``1``: every evaluation), or is
    listed, raises ``InjectedFault`` while its candidate is being built.
``kill_every: k`` / ``kill_seeds: [seed, ...]``
    such an evaluation sends SIGKILL to the process running it (a worker, or the run itself
    with the serial executor): a crash the evaluation cannot catch.
``once_dir: path``
    with the two above: kill only the first time a seed is met (a marker file per seed is
    left in ``path``), so a retried task, or a resumed run, then goes on.
``kill_always_seeds: [seed, ...]``
    kill every time, whatever ``once_dir`` says (a task that never survives its retry).

Seeds are the ones ``gesp_evo.experiment.seeds.eval_seed`` gives, so a test can aim at one
evaluation ``(generation, index)`` of a run.

The problems call ``inject(seed)`` where they build a candidate; the rest of the code treats
what happens as it would a real fault.
"""

from __future__ import annotations

import json
import os
import signal
from pathlib import Path
from typing import Any

ENV_VAR = "GESP_EVO_TEST_FAULTS"


class InjectedFault(RuntimeError):
    """The exception ``raise_every`` raises."""


_cached: tuple[str | None, dict[str, Any]] = (None, {})


def _spec() -> dict[str, Any]:
    global _cached
    text = os.environ.get(ENV_VAR)
    if text != _cached[0]:
        _cached = (text, json.loads(text) if text else {})
    return _cached[1]


def inject(seed: int) -> None:
    """Raise or die here if the fault spec says so for this evaluation seed."""
    spec = _spec()
    if not spec:
        return
    k = spec.get("raise_every")
    if (k and seed % int(k) == 0) or seed in spec.get("raise_seeds", ()):
        raise InjectedFault(f"injected fault (seed {seed})")
    if seed in spec.get("kill_always_seeds", ()):
        os.kill(os.getpid(), signal.SIGKILL)
    k = spec.get("kill_every")
    if (k and seed % int(k) == 0) or seed in spec.get("kill_seeds", ()):
        once = spec.get("once_dir")
        if once is not None:
            marker = Path(once) / f"killed-{seed}"
            if marker.exists():
                return
            marker.touch()
        os.kill(os.getpid(), signal.SIGKILL)
