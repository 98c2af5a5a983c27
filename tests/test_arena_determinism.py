"""Determinism: one controller gives bit-identical curves and visited grids twice in one env,
in a second env of the same process, and in a fresh process."""

from __future__ import annotations

import hashlib
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np

from gesp_evo.controllers.elman import Elman
from gesp_evo.environments.arena.env import ExploreArenaEnv
from gesp_evo.evaluation import rollout

REPO = Path(__file__).resolve().parent.parent

SCRIPT = textwrap.dedent("""
    import hashlib, sys
    import numpy as np
    from gesp_evo.controllers.elman import Elman
    from gesp_evo.environments.arena.env import ExploreArenaEnv
    from gesp_evo.evaluation import rollout

    def digest(arena, seed, t_max):
        env = ExploreArenaEnv(arena, t_max=t_max)
        theta = np.random.default_rng(seed).normal(0.0, 1.5, 171)
        ev = rollout(env, Elman(theta), None, env.max_steps)
        pose = np.asarray(env.robot_pose(), dtype=np.float64)
        env.close()
        h = hashlib.sha256()
        for a in (ev.curve, ev.descriptor, pose):
            h.update(np.ascontiguousarray(a).tobytes())
        return h.hexdigest()

    if __name__ == "__main__":
        print(digest(sys.argv[1], int(sys.argv[2]), float(sys.argv[3])))
""")


def digest(env: ExploreArenaEnv, seed: int) -> str:
    theta = np.random.default_rng(seed).normal(0.0, 1.5, 171)
    ev = rollout(env, Elman(theta), None, env.max_steps)
    h = hashlib.sha256()
    for a in (ev.curve, ev.descriptor, np.asarray(env.robot_pose(), dtype=np.float64)):
        h.update(np.ascontiguousarray(a).tobytes())
    return h.hexdigest()


def test_same_controller_same_result_in_process():
    a = ExploreArenaEnv("obstacles", t_max=10.0)
    b = ExploreArenaEnv("obstacles", t_max=10.0)
    try:
        first = digest(a, 11)
        digest(a, 12)  # another controller in between must leave no trace
        assert digest(a, 11) == first
        assert digest(b, 11) == first
        assert digest(a, 12) != first
    finally:
        a.close()
        b.close()


def test_same_result_in_fresh_process(tmp_path):
    script = tmp_path / "det.py"
    script.write_text(SCRIPT)
    env = ExploreArenaEnv("hard_race", t_max=10.0)
    try:
        here = digest(env, 7)
    finally:
        env.close()
    out = subprocess.run([sys.executable, str(script), "hard_race", "7", "10.0"], cwd=REPO,
                         capture_output=True, text=True, timeout=120, check=True)
    assert out.stdout.strip().splitlines()[-1] == here
