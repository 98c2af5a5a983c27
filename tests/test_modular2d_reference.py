"""Fidelity against the original Box2D world (seed 2 reference robots, docs/modular2d.md).

Full 4800-frame trajectories of larger robots are chaotic (contact order and solver
convergence differ between Box2D and Chipmunk), so this checks what must hold: exact counts,
the x = 5.0 robots, the air phase of small robots before they land, and the distribution of
problem-specific kill frames. ``benchmarks/reference_robots.py`` prints the robot-by-robot table.
"""

from __future__ import annotations

import csv
from pathlib import Path

import numpy as np
import pytest

from gesp_evo.encodings import reference
from gesp_evo.environments.modular2d.env import Modular2DEnv
from gesp_evo.evaluation import rollout
from gesp_evo.stopping import ProgressRate

DATA = Path(__file__).parent / "data"


@pytest.fixture(scope="module")
def robots():
    with (DATA / "reference_initpop_seed2.csv").open() as fh:
        rows = list(csv.DictReader(fh))
    traj = np.load(DATA / "reference_initpop_seed2_traj.npz")
    genomes = reference.reference_initial_population(2, 30)
    env = Modular2DEnv(None, "rough_seed4")
    out = []
    for k, (g, row) in enumerate(zip(genomes, rows, strict=True)):
        env.set_body(g.decode())
        ev = rollout(env, None, ProgressRate(0.04), 4800)
        out.append((row, traj[f"arr_{k}"], env.body_counts(), ev))
    return out


def test_counts_match(robots):
    for row, _traj, counts, _ev in robots:
        assert counts == {k: int(row[k]) for k in ("n_tree_nodes", "n_bodies", "n_joints")}


def test_single_box_robots_sit_at_five_and_die_at_frame_125(robots):
    singles = [(row, ev) for row, _t, c, ev in robots if c["n_bodies"] == 1]
    assert len(singles) == 3
    for row, ev in singles:
        assert ev.steps == int(row["ps_kill_frame"]) == 125
        assert np.abs(ev.curve - 5.0).max() < 1e-4


def test_small_robots_follow_the_original_until_they_land(robots):
    checked = 0
    for _row, traj, counts, ev in robots:
        if counts["n_bodies"] <= 5:
            n = min(20, ev.steps)
            assert np.abs(ev.curve[:n] - traj[:n]).max() < 5e-3
            checked += 1
    assert checked >= 15


def test_kill_frame_distribution_matches(robots):
    ours = np.array([ev.steps for *_x, ev in robots])
    theirs = np.array([int(row["ps_kill_frame"]) for row, *_x in robots])
    assert abs(np.median(ours) - np.median(theirs)) <= 5
    assert np.mean(np.abs(ours - theirs) <= 5) >= 0.5  # most robots die within 5 frames


@pytest.mark.slow
def test_median_final_objective_without_stopping_matches(robots):
    """The original's median final f over the 30 robots is 4.99; target within 0.5."""
    env = Modular2DEnv(None, "rough_seed4")
    finals = []
    genomes = reference.reference_initial_population(2, 30)
    for g in genomes:
        env.set_body(g.decode())
        finals.append(rollout(env, None, None, 4800, keep_curve=False).fitness)
    theirs = [float(row["final_f"]) for row, *_x in robots]
    assert abs(np.median(finals) - np.median(theirs)) <= 0.5
