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
    "modular2d": ("configs/modular2d/lsystem_gesp_paper.yaml",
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
#: 16+ modules). When GESP's default rule became the simple one, the configs that replicate the
#: paper came to name its rule (``classic``, ``mujoco``; ``modular2d``'s config also moved to
#: lsystem_gesp_paper.yaml) and ``nested_arena``'s body GESP took the default, which decides as
#: the paper's on a best-so-far curve: these four moved only through the config the store keeps
#: (their result tables, ``result_rows``, are the earlier tree's row for row).
#: ``nested_modular2d`` moved through its dynamics: its inner GESP takes the default rule.
DIGESTS: dict[str, str] = {
    "classic": "35fb9ef067eb189822cddf467eb5b2831449e0134883435f7e5b3bf556092473",
    "modular2d": "ab64aad5d25997ab9306b6658c2ef369805793b522b2a3d45c227e27cb813167",
    "arena": "6430bf16d94f5861390cbc7c47d33aacbace05bcb8b5d384bac13b6fa90770ac",
    "nested_modular2d": "5aa6139954a505a46ee7c1c30cd2d59443acafec081b19719a048105700bbbe3",
    "nested_arena": "c8f97eee1e55b35ca41459086f5ddb957d9ef53ff1faa10bf396a92fbcd018a6",
    "mujoco": "1f6ab846cb6ad119fb304b3250edba769d1011496136d949de50f0473c9d4f2d",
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
