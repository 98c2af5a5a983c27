"""Behaviour held still across refactors: one small-budget run of every shipped config family
writes a store whose results tables hash to the digest recorded here.

The digests were recorded on the landed main before the core redesign (4ac924c). A change meant
to keep behaviour (a refactor, a move, a speed-up) must leave them untouched; a change meant to
alter the dynamics or the search (the 2D world's fidelity work, say) renews the digests of the
families it touches, in the same commit, and says so. Regenerate with
``python -m tests.test_behaviour_hashes`` (prints the table to paste below).

What is hashed: every row of every table of ``run.db`` except what the clock decides
(``evaluations.wall_seconds``, the ``meta`` table's timestamps and status, and any ``wall`` key
in a checkpoint's state, and the pickled pycma object inside it, which carries pycma's own timer;
the learner's state still shows in every evaluation after it).
"""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Any

import pytest

from tests.store_dumps import store_digest

ROOT = Path(__file__).resolve().parents[1]

#: family -> (config, overrides, needs); ``needs`` is an importable module the family requires.
FAMILIES: dict[str, tuple[str, dict[str, Any], str | None]] = {
    "classic": ("configs/classic/pendulum_gesp.yaml",
                {"budget": {"steps": 8000}, "reevaluate": {"final_episodes": 2}}, None),
    "modular2d": ("configs/modular2d/lsystem_gesp.yaml",
                  {"budget": {"steps": 60000}, "learner.population": 10,
                   "task.t_max": 1200, "task.reeval_t_max": 1500}, None),
    "arena": ("configs/arena/obstacles_nipes_gesp.yaml",
              {"budget": {"steps": 1500}, "task.t_max": 50}, None),
    "nested_modular2d": ("configs/nested/lsystem_gesp_two_level.yaml",
                         {"budget": {"steps": 40000}, "learner.mu": 2, "learner.lambda": 2,
                          "nested.learner.popsize": 4, "nested.budget": {"evaluations": 8},
                          "task.t_max": 800, "task.reeval_t_max": 800}, None),
    "nested_arena": ("configs/nested/arena_obstacles_gesp_two_level.yaml",
                     {"budget": {"steps": 2400}, "learner.mu": 2, "learner.lambda": 2,
                      "nested.learner.popsize": 4, "nested.budget": {"evaluations": 8},
                      "task.t_max": 40}, None),
    "mujoco": ("configs/mujoco/swimmer_gesp.yaml",
               {"budget": {"steps": 4000}, "task.t_max": 200, "reevaluate": {"final_episodes": 1}},
               "mujoco"),
}

#: Recorded at 4ac924c (before the core redesign); ``modular2d`` renewed when 2D creatures of
#: 31+ modules went from 4 to 3 solver iterations per joint, and again when creatures of 16-30
#: modules did too (``nested_modular2d`` moved neither time: its small run has no creature of
#: 16+ modules).
DIGESTS: dict[str, str] = {
    "classic": "f71b08fa9f41334a8166701e558e3417bbc27a42afbff4ca053bdc2ae94270b7",
    "modular2d": "abfe59aaf56d62a18d333839b3086f0e514d3f734b0685f7eddf22e01280c9b4",
    "arena": "6430bf16d94f5861390cbc7c47d33aacbace05bcb8b5d384bac13b6fa90770ac",
    "nested_modular2d": "39cb778cccbb60ad151ff505a4ea6765779ce2076b464f70516ff6d51dd003cd",
    "nested_arena": "919e250240e296209b177fd8ec9353c3c2514167097b1272d36ea1689b6fc2cf",
    "mujoco": "a615d193e6f14511666ccaaa76e4981ef2f95ad68d185393dc9b931003cd52f1",
}

def run_family(family: str, out: Path) -> str:
    from gesp_evo.experiment.config import load_experiment
    from gesp_evo.experiment.runner import run_experiment

    config, overrides, _ = FAMILIES[family]
    cfg, raw = load_experiment(ROOT / config, overrides)
    run_experiment(cfg, raw, out, progress=False)
    return store_digest(out / "run.db")


@pytest.mark.parametrize("family", list(FAMILIES))
def test_a_small_run_of_each_family_writes_the_recorded_store(family, tmp_path):
    needs = FAMILIES[family][2]
    if needs is not None:
        from tests.requirements import require_module  # here: the file also runs as a script

        require_module(needs, extra=needs)
    assert family in DIGESTS, f"no digest recorded for {family}"
    assert run_family(family, tmp_path / family) == DIGESTS[family]


if __name__ == "__main__":
    import tempfile

    wanted = sys.argv[1:] or list(FAMILIES)
    with tempfile.TemporaryDirectory() as tmp:
        for fam in wanted:
            print(f'    "{fam}": "{run_family(fam, Path(tmp) / fam)}",', flush=True)
