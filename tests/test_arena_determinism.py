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


#: a body a nested obstacles run evolved (seed 2 of benchmarks/stoppers_at_scale.py): with
#: ``reset`` respawning the robot alone, its first controller below parted from its first
#: episode at step 78 of 300 once the other two had run
EVOLVED = {"kind": "wheeled", "length": 0.19221918746449645, "width": 0.0946653868369481,
           "wheels": [{"side": "left", "position": 0.20289156876726877, "radius": 0.029571715033479457},
                      {"side": "right", "position": 0.718641052829739, "radius": 0.015},
                      {"side": "right", "position": 0.3507250456887414, "radius": 0.05},
                      {"side": "right", "position": 1.0, "radius": 0.015299203915658062},
                      {"side": "left", "position": -0.5623127319285603, "radius": 0.025240526456884516}],
           "sensors": [
               {"outline": 0.566379535082015, "yaw": 0.3419354581297672, "range": 0.6589011565512233},
               {"outline": 0.5256148158014177, "yaw": -0.8575445782747854, "range": 0.23776416354089241},
               {"outline": 0.8846122632044278, "yaw": -0.387254075252804, "range": 0.4336925617117682}],
           "limits": {"wheels": [2, 6], "sensors": [1, 4]}}


def test_an_episode_is_the_same_whatever_ran_before_it_in_the_env():
    """A controller's episode equals its first one after other controllers' episodes in the
    same env: what a serial run, a worker of a pool and a resumed run (each with a history of
    its own) must agree on. Full obstacles episodes (300 steps) of an evolved body."""
    from gesp_evo.encodings import genome_from_dict
    from gesp_evo.experiment.config import load_experiment
    from gesp_evo.experiment.problems_arena import ArenaProblem

    cfg, _ = load_experiment(REPO / "configs" / "nested" / "arena_obstacles_standard.yaml")
    problem = ArenaProblem(cfg.task)
    body = problem.decode_body(genome_from_dict(EVOLVED))
    space = problem.controller_space(body)
    rng = np.random.default_rng(0)
    xs = [rng.normal(0.0, 1.0, space.size) for _ in range(3)]
    try:
        firsts = [problem.evaluate_controller(body, space, x, None, 7) for x in xs]
        for k in (0, 1, 2, 0):
            ev = problem.evaluate_controller(body, space, xs[k], None, 7)
            assert len(ev.curve) == 300
            assert np.array_equal(ev.curve, firsts[k].curve), k
            assert np.array_equal(ev.descriptor, firsts[k].descriptor), k
    finally:
        problem.env.close()
