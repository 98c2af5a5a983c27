"""Where the pymunk world used to part from the original Box2D world, scene by scene.

Each test is a minimal scene with the number the original engine gives for it (Box2D 2.3.10,
the original's version, run with the original's settings: 1/50 s steps, 180 velocity and 60
position iterations, sleeping and continuous collision on; the numbers are written down here, the
project does not depend on Box2D). Where a cause was fixed, the test also shows that the world
without the fix misses the number, so each one can fail.

Reference robots: ``tests/data/reference_initpop_seeds4-33.csv`` holds, for the first 20 initial
L-System individuals of seeds 4-33, the counts, the episode length (4800, or less when the
episode ended on x < 0), the final f and the problem-specific kill frame of the original run;
``reference_initpop_seeds4-13_2to5_bodies_first60.npz`` the first 60 frames of f of its 2-5
body robots of seeds 4-13; ``reference_initpop_resting_traj.npz`` the original's whole
4800-frame f trajectory (float32, keys ``s{seed}_i{idx}``) of the three robots of the resting
scene below (5/1, 5/3, 6/13), cut from the original's trajectories of that population.
``benchmarks/reference_robots.py`` prints the whole comparison.
"""

from __future__ import annotations

import csv
import math
from pathlib import Path

import numpy as np
import pytest

from gesp_evo.encodings import reference_initial_population
from gesp_evo.environments.modular2d.body import (
    BodySpec,
    ModuleParams,
    Node,
    Oscillator,
    single_module_body,
)
from gesp_evo.environments.modular2d.builder import PhysicsParams
from gesp_evo.environments.modular2d.env import Modular2DEnv, body_counts
from gesp_evo.environments.modular2d.terrain import Terrain
from gesp_evo.evaluation import rollout

DATA = Path(__file__).parent / "data"
DT = 1.0 / 50.0


def _rows() -> list[dict[str, str]]:
    with (DATA / "reference_initpop_seeds4-33.csv").open() as fh:
        return list(csv.DictReader(fh))


def _population(seed: int) -> list:
    return reference_initial_population(seed, 20)


def _height_ahead(env: Modular2DEnv) -> float:
    """Root centre height as the original reports it (see env.py, "Step order")."""
    b = env.built.root
    return b.position.y + b.velocity.y * DT


# -- landings: continuous collision ------------------------------------------------------------
@pytest.mark.parametrize("continuous", [True, False])
def test_a_dropped_box_lands_without_sinking_as_in_box2d(continuous):
    """Box2D: a 0.2 x 0.8 box dropped from the spawn reaches the pad in frame 28 and is then
    0.0152 m above its resting height (5.4), never lower (its time-of-impact pass stops it at
    three linear slops of overlap). Chipmunk alone sinks 0.024 m *below* resting height for two
    frames and is pushed back over the next ten."""
    params = PhysicsParams(continuous_landing=continuous)
    env = Modular2DEnv(single_module_body(ModuleParams("rect", width=0.2, height=0.8)),
                       physics=params)
    env.reset()
    heights = []
    for _ in range(100):
        env.step(0)
        heights.append(_height_ahead(env) - 5.4)
    heights = np.array(heights)
    landed = int(np.argmax(heights < 0.05)) + 1  # first frame near the ground
    assert landed == 28  # Box2D: 28
    lowest = float(heights[landed - 1:].min())
    if continuous:
        assert lowest == pytest.approx(0.0152, abs=0.004)  # Box2D: 0.0152
        assert env.land_events == 1
        # Box2D: 5.0 exactly; Chipmunk's two-point contact solve that follows leaves ~2e-5
        assert abs(env.root_x - 5.0) < 5e-5
    else:
        assert lowest < -0.02  # the sink the landing pass removes


@pytest.mark.parametrize("continuous", [True, False])
def test_small_reference_robots_follow_the_original_through_their_landing(continuous):
    """2-5 body robots land around frame 28. With Box2D's landing all 77 of seeds 4-13 stay
    within 0.1 m of the original through frame 40 and two thirds within 0.02 m; without it one
    in eight parts at the landing."""
    traj = np.load(DATA / "reference_initpop_seeds4-13_2to5_bodies_first60.npz")
    env = Modular2DEnv(None, physics=PhysicsParams(continuous_landing=continuous), t_max=40)
    errors = []
    pops: dict[int, list] = {}
    for key in traj.files:
        seed, idx = (int(p[1:]) for p in key.split("_"))
        pop = pops.setdefault(seed, _population(seed))
        env.set_body(pop[idx].decode())
        ev = rollout(env, None, None, 40)
        ref = traj[key][:40].astype(np.float64)
        n = min(len(ref), ev.steps)
        errors.append(float(np.abs(ev.curve[:n] - ref[:n]).max()))
    errors = np.array(errors)
    assert len(errors) == 77
    if continuous:
        assert np.all(errors <= 0.1) and np.mean(errors <= 0.02) >= 0.65
    else:
        assert np.mean(errors <= 0.1) < 0.9


# -- joint limits: Box2D's slop and no speculative stop --------------------------------------
def _leg_into_limit(offset: float) -> BodySpec:
    return BodySpec(
        (Node(ModuleParams("rect", width=0.5, height=0.5)),
         Node(ModuleParams("rect", width=0.2, height=0.8), parent=0, site="left", oscillator=1)),
        (Oscillator(), Oscillator(offset=offset)),
    )


@pytest.mark.parametrize("offset", [math.pi, -math.pi])
def test_a_joint_driven_into_its_limit_rests_past_it_within_the_slop(offset):
    """Box2D stops a revolute joint only once it is at or past a limit and pulls it back only
    beyond its angular slop (2 deg), so a leg driven into its limit rests 1.57 deg (+pi) or
    1.26 deg (-pi) past it (peaks 4.0 / 3.2 deg on the way). The speculative cap this world had
    stopped it exactly on the limit (0 deg), which makes every limb of a creature that lies on
    its limits a little shorter-reaching than the original's."""
    env = Modular2DEnv(_leg_into_limit(offset), "flat")
    env.reset()
    angles = []
    for _ in range(300):
        env.step(0)
        angles.append(env.joint_angles()[0])
    excess = np.degrees(np.abs(angles) - math.pi / 2)
    assert 0.5 < excess[-1] <= 2.0 + 1e-9
    assert excess.max() < 4.5


#: The resting scene: (seed, idx, bound in m). Robots 5/1 and 5/3 rest in the original (it moves
#: them by less than 0.001 m after frame 300). Robot 6/13 does not rest there: it lies still
#: until frame ~1300, then rocks over its limits, back 0.8 m and forward 1.1 m, twice; this world
#: rocks it in the same phases, but where the turning points fall is chaotic in both worlds:
#: solver rates from 2.5 to 6 iterations per joint put them 0.09-0.41 m from the original's.
#: The robot is chaotic before frame 300 too: at some fixed counts (100, 115, 120, 130) its
#: landing carries it forward to x ~ 8 instead of back to x ~ 2 as in the original, and it then
#: rocks 0.9-1.5 m apart from the original; the bound holds the world's rule, not every count.
RESTING = [(5, 1, 0.05), (5, 3, 0.05), (6, 13, 0.5)]
#: Frame from which the movement is compared: the landing and the first settle are over.
REST_FROM = 300


def _moved_apart(seed: int, idx: int, physics: PhysicsParams | None = None) -> float:
    """The largest distance, over frames 300-4800, between how far this world has moved the
    robot since frame 300 and how far the original moved it (its reference trajectory)."""
    theirs = np.load(DATA / "reference_initpop_resting_traj.npz")[f"s{seed}_i{idx}"]
    env = Modular2DEnv(_population(seed)[idx].decode(), physics=physics)
    ev = rollout(env, None, None, 4800)
    assert ev.steps == len(theirs) == 4800
    ours = ev.curve[REST_FROM - 1:] - ev.curve[REST_FROM - 1]
    moved = theirs[REST_FROM - 1:].astype(np.float64) - float(theirs[REST_FROM - 1])
    return float(np.abs(ours - moved).max())


@pytest.mark.parametrize(("seed", "idx", "bound"), RESTING)
def test_large_creatures_lying_on_their_limits_move_as_in_the_original(seed, idx, bound):
    """Reference robots of 28-37 bodies whose joints all end on their limits follow the
    original's own movement from frame 300 on, frame by frame, within the bound (see
    ``RESTING``): they rest where it rests them and rock where it rocks them, and do not creep
    off the terrain. The bound is against the original's movement, not stillness, because the
    original itself moves robot 6/13 by up to 1.1 m."""
    row = next(r for r in _rows() if (int(r["seed"]), int(r["idx"])) == (seed, idx))
    assert int(row["steps"]) == 4800
    assert _moved_apart(seed, idx) < bound


def test_with_too_few_iterations_a_rocking_creature_creeps():
    """At 2 iterations per joint robot 6/13 creeps: it ends up 2 m from the original's
    movement, four times the scene's bound."""
    two = PhysicsParams(iterations_per_joint=2.0, large_iterations_per_joint=2.0)
    assert _moved_apart(6, 13, two) > 4 * RESTING[2][2]


@pytest.mark.parametrize(
    ("seed", "idx", "ablation"),
    [(5, 1, {"speculative_limits": False}), (6, 13, {"iterations_per_joint": 0.0})],
    ids=["chipmunk-limits", "30-iterations"],
)
def test_without_the_fixes_large_creatures_creep_off(seed, idx, ablation):
    """The same robots with Chipmunk's own limits (corrected back to the limit with velocity)
    or with a fixed 30 solver iterations crawl backwards off the terrain (x < 0)."""
    env = Modular2DEnv(_population(seed)[idx].decode(), physics=PhysicsParams(**ablation))
    ev = rollout(env, None, None, 4800, keep_curve=False)
    assert ev.steps < 4800


# -- solver iterations ----------------------------------------------------------------------
def test_solver_iterations_grow_with_the_joint_count():
    """Gauss-Seidel needs more sweeps the more joints a creature has: 4 per joint, 3 per joint
    from 15 joints on (creatures of 16+ modules); at least 30, and Box2D's 180 is the cap."""
    p = PhysicsParams()
    assert [p.solver_iterations(n) for n in (0, 1, 7, 9, 14, 15, 29, 30, 36, 39)] == [
        30, 30, 30, 36, 56, 45, 87, 90, 108, 117]
    assert [p.solver_iterations(n) for n in (60, 70)] == [180, 180]
    assert p.solver_schedule(39) == (1, 117)  # one step per frame: sub-steps are opt-in
    assert PhysicsParams(large_iterations_per_joint=4.0).solver_iterations(39) == 156
    assert PhysicsParams(iterations_per_joint=0.0).solver_iterations(39) == 30
    env = Modular2DEnv(_population(5)[1].decode())
    env.reset()
    assert env.space.iterations == 3 * 36
    fixed = Modular2DEnv(_population(5)[1].decode(), iterations=50)
    fixed.reset()
    assert fixed.space.iterations == 50


# -- materials ------------------------------------------------------------------------------
@pytest.mark.parametrize(("slope_deg", "box2d_slide"), [(20.0, 0.0), (30.0, 1.3531)])
def test_friction_on_a_slope_matches_box2d(slope_deg, box2d_slide):
    """Module-ground friction is Box2D's mix sqrt(0.1 * 2.5) = 0.5: a 0.5 m box holds on a 20
    deg slope and slides 1.353 m in 2 s on a 30 deg one (Box2D: 1.3531 m, 1.3397 m/s)."""
    k = math.tan(math.radians(slope_deg))
    terrain = Terrain(points=np.array([[0.0, 0.0], [20.0, 20.0 * k]]))
    nx, ny = -math.sin(math.radians(slope_deg)), math.cos(math.radians(slope_deg))
    start = (10.0 + nx * 0.265, 10.0 * k + ny * 0.265)  # resting on the slope
    env = Modular2DEnv(single_module_body(ModuleParams("rect", width=0.5, height=0.5)), terrain,
                       mode="test", physics=PhysicsParams(spawn=start))
    env.reset()
    env.built.root.angle = math.radians(slope_deg)
    for _ in range(100):
        env.step(0)
    b = env.built.root
    slid = math.hypot(b.position.x - start[0], b.position.y - start[1])
    assert slid == pytest.approx(box2d_slide, abs=0.05)
    if box2d_slide:
        assert b.velocity.length == pytest.approx(1.3397, abs=0.01)


# -- the objective on the kill frame --------------------------------------------------------
def test_an_episode_ending_on_x_below_zero_keeps_the_last_positive_x():
    """The original kept its fitness at the last frame whose x was positive; the kill frame's
    negative x is reported only as ``info["root_x"]``."""
    slope = Terrain(points=np.array([[-5.0, 0.0], [5.0, 10.0], [12.0, 10.0]]))  # 45 deg
    start = (1.0 - 0.415 / math.sqrt(2), 6.0 + 0.415 / math.sqrt(2))
    env = Modular2DEnv(single_module_body(ModuleParams("rect", width=0.5, height=0.8)), slope,
                       physics=PhysicsParams(spawn=start), t_max=600)
    env.reset()
    env.built.root.angle = math.radians(45.0)
    xs, fs, info = [], [], {}
    for _ in range(600):
        _obs, f, terminated, _tr, info = env.step(0)
        xs.append(info.get("root_x", info["objective"]))
        fs.append(f)
        if terminated:
            break
    assert terminated and xs[-1] < 0.0 < fs[-1]
    assert fs[-1] == xs[-2] == info["objective"]  # the previous frame's, positive, x
    ev = rollout(env, None, None, 600)  # unturned box: it slides off too, a little later
    assert ev.outcome == "terminated" and ev.fitness == ev.curve[-1] == ev.curve[-2] > 0.0


def test_no_reference_robot_scores_below_zero_in_train_mode():
    """Among the reference robots the episodes that end on x < 0 score their last positive x."""
    rows = [r for r in _rows() if int(r["steps"]) < 4800][:6]
    env = Modular2DEnv(None)
    for r in rows:
        env.set_body(_population(int(r["seed"]))[int(r["idx"])].decode())
        ev = rollout(env, None, None, 4800, keep_curve=False)
        assert ev.fitness >= 0.0


def test_counts_match_for_all_600_reference_robots():
    """Tree nodes, built bodies and joints after build-time pruning, robot by robot."""
    pops: dict[int, list] = {}
    rows = _rows()
    assert len(rows) == 600
    for r in rows:
        seed = int(r["seed"])
        pop = pops.setdefault(seed, _population(seed))
        counts = body_counts(pop[int(r["idx"])].decode())
        assert counts == {k: int(r[k]) for k in ("n_tree_nodes", "n_bodies", "n_joints")}, r
