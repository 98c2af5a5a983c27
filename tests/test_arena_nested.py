"""Morphology evolution in the arena: the wheeled body encoding, bodies swapped through one
PyBullet env, controllers sized by the body, nested runs end to end, the controller archive."""

from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from gesp_evo.controllers.arena import ArenaControllerSpace, inherit_controller
from gesp_evo.controllers.elman import Elman, elman_n_params
from gesp_evo.encodings import GENOMES, genome_from_dict
from gesp_evo.encodings.wheeled import (
    FLOOR_CLEARANCE,
    HEIGHT,
    LENGTH,
    SENSORS,
    STABILITY_MARGIN,
    WHEEL_GAP,
    WHEEL_RADIUS,
    WHEEL_SPACING,
    WHEELS,
    WIDTH,
    SensorGene,
    WheeledGenome,
    WheelGene,
    sensors_clear,
    stability_margin,
)
from gesp_evo.environments.arena.env import ExploreArenaEnv, check_start
from gesp_evo.environments.arena.spec import arena_from_dict, load_arena
from gesp_evo.errors import EncodingError
from gesp_evo.evaluation import rollout
from gesp_evo.experiment.config import load_experiment
from gesp_evo.experiment.runner import run_experiment
from gesp_evo.experiment.store import Store
from tests.body_stopper_runs import bodies_of
from tests.cli_checks import assert_run_refused, edited
from tests.store_dumps import result_rows

ROOT = Path(__file__).resolve().parents[1]
TWO_LEVEL = ROOT / "configs" / "nested" / "arena_obstacles_gesp_two_level.yaml"
ARCHIVE = ROOT / "configs" / "nested" / "arena_obstacles_gesp_archive.yaml"

#: a tiny nested arena run: 2 outer generations of 2 + 4 bodies, 6 inner NIPES evaluations of
#: 3 s each
TINY = {
    "task.t_max": 30, "learner.mu": 2, "learner.lambda": 4, "nested.learner.popsize": 3,
    "nested.budget.evaluations": 6, "budget.generations": 2, "budget.steps": 10_000_000,
    "reevaluate.final_episodes": 1,
}


def genomes(n: int, seed: int) -> list[WheeledGenome]:
    """``n`` genomes: fresh random ones, each followed by a chain of mutants."""
    rng = np.random.default_rng(seed)
    out: list[WheeledGenome] = []
    g = WheeledGenome.random(rng)
    for i in range(n):
        g = WheeledGenome.random(rng) if i % 4 == 0 else g.mutate(rng)
        out.append(g)
    return out


BODIES = genomes(1000, 11)
DECODED = [g.decode() for g in BODIES]


# -- the encoding contract -----------------------------------------------------------------------
def test_the_encoding_is_registered_and_a_config_can_name_it():
    assert GENOMES["wheeled"] is WheeledGenome
    cfg, _ = load_experiment(TWO_LEVEL)
    assert cfg.task.genome is not None and cfg.task.genome.type == "wheeled"


def test_json_round_trips_are_exact_for_random_and_mutated_genomes():
    for g in BODIES:
        text = json.dumps(g.to_dict())
        back = genome_from_dict(json.loads(text))
        assert back == g and json.dumps(back.to_dict()) == text
    for g, r in zip(BODIES[:100], DECODED, strict=False):  # decode is a pure function
        assert genome_from_dict(json.loads(json.dumps(g.to_dict()))).decode() == r


def test_random_and_mutate_are_seeded_and_mutate_leaves_the_parent_alone():
    a = genomes(50, 5)
    b = genomes(50, 5)
    assert a == b
    assert genomes(50, 6) != a
    parent = a[0]
    before = parent.to_dict()
    rng = np.random.default_rng(0)
    children = [parent.mutate(rng) for _ in range(20)]
    assert parent.to_dict() == before
    assert sum(c != parent for c in children) >= 15  # mutation does change genomes
    counts = {g.body_type for g in BODIES}
    assert {n for n, _ in counts} == set(range(WHEELS[0], WHEELS[1] + 1))
    assert {s for _, s in counts} == set(range(SENSORS[0], SENSORS[1] + 1))


def test_every_decoded_body_is_a_valid_layout():
    """No wheel in the chassis or on another wheel, every wheel on the floor, the chassis clear
    of it, the centre of mass inside the contacts, sensors clear of wheels, and the body fits
    at the start of both paper arenas."""
    arenas = [load_arena("obstacles"), load_arena("hard_race")]
    casters = 0
    for g, r in zip(BODIES, DECODED, strict=True):
        L, W, H = r.chassis_size
        assert LENGTH[0] <= L <= LENGTH[1] and WIDTH[0] <= W <= WIDTH[1] and H == HEIGHT
        assert WHEELS[0] <= r.n_wheels <= WHEELS[1] and SENSORS[0] <= r.n_sensors <= SENSORS[1]
        assert r.n_wheels == len(g.wheels) and r.n_sensors == len(g.sensors)
        ride = r.ride_height
        assert ride - H / 2 >= FLOOR_CLEARANCE - 1e-12
        sides = {1.0: [], -1.0: []}
        for w in r.wheels:
            x, y, z = w.position
            assert WHEEL_RADIUS[0] - 1e-12 <= w.radius <= WHEEL_RADIUS[1]
            assert abs(y) - w.width / 2 >= W / 2 + WHEEL_GAP - 1e-12  # outside the chassis
            assert abs(x) + w.radius <= L / 2 + 1e-9  # within its length
            assert w.radius - z == pytest.approx(ride, abs=1e-12)  # tread on the floor
            sides[math.copysign(1.0, y)].append((x, w.radius))
        for side in sides.values():
            assert side, "each side needs a wheel to steer"
            side.sort()
            for (x0, r0), (x1, r1) in zip(side, side[1:], strict=False):
                assert x1 - x0 >= r0 + r1 + WHEEL_SPACING - 1e-9
        assert stability_margin(r) >= STABILITY_MARGIN - 1e-12
        assert sensors_clear(r)
        for s in r.sensors:
            px, py, pz = s.position
            assert pz == 0.0
            # on the outline, 1 mm out: outside the chassis, within 1 mm of it
            gap = max(abs(px) - L / 2, abs(py) - W / 2)
            assert 0.0 < gap <= 0.0011
        if r.caster:
            casters += 1
            cx, cy = r.caster_position
            assert abs(cx) + r.caster_radius <= L / 2 and abs(cy) + r.caster_radius <= W / 2
            assert r.caster_radius <= ride
        for a in arenas:
            check_start(a, r)
    assert 0 < casters < len(BODIES)  # the caster comes only where a layout needs it


def test_every_decoded_body_builds_and_stands_still_at_rest_in_pybullet():
    """250 bodies (chains of mutants from fresh genomes) through one env: each spawned at the
    start of an empty arena with its wheels held at zero speed moves its root by less than 1 mm
    over 2 s and stays level."""
    arena = arena_from_dict({"name": "empty", "size": 2.0, "t_max": 2.0,
                             "solver_iterations": 50})
    env = ExploreArenaEnv(arena)
    worst = 0.0
    try:
        for g, r in zip(BODIES[:250], DECODED[:250], strict=True):
            env.set_robot(r)
            env.reset()
            p = env.bullet_client  # the env may rebuild its server on a reset
            pos0, _ = p.getBasePositionAndOrientation(env._body)
            zero = np.zeros(r.n_wheels, dtype=np.float32)
            for _ in range(20):
                env.step(zero)
            pos, orn = p.getBasePositionAndOrientation(env._body)
            worst = max(worst, math.dist(pos0, pos))
            roll, pitch, _ = p.getEulerFromQuaternion(orn)
            assert abs(roll) < 0.01 and abs(pitch) < 0.01, g.to_dict()
            assert pos[2] - HEIGHT / 2 > 0.9 * FLOOR_CLEARANCE
    finally:
        env.close()
    assert worst < 0.001, f"a body moved {worst * 1000:.3f} mm at rest"


@pytest.mark.parametrize(
    "edit, field",
    [
        (lambda d: d["wheels"].extend([d["wheels"][0]] * 6), "wheels: a wheeled body needs 2-6"),
        (lambda d: d.update(wheels=d["wheels"][:1]), "wheels: a wheeled body needs 2-6"),
        (lambda d: d["wheels"][1].update(radius=-0.02), "wheels[1].radius: must be within"),
        (lambda d: d.update(sensors=[]), "sensors: a wheeled body needs 1-4"),
        (lambda d: d["sensors"][0].update(outline=1.5), "sensors[0].outline"),
        (lambda d: d["wheels"][0].update(side="up"), "wheels[0].side"),
        (lambda d: d.update(length="long"), "length: must be a number"),
        (lambda d: d["wheels"][0].pop("radius"), "wheels[0].radius: missing"),
        (lambda d: d.update(colour="red"), "unknown field(s) ['colour']"),
    ],
)
def test_bad_wheeled_genome_dicts_name_the_field(edit, field):
    d = json.loads(json.dumps(BODIES[3].to_dict()))
    edit(d)
    with pytest.raises(EncodingError) as info:
        genome_from_dict(d)
    assert field in str(info.value) and "\n" not in str(info.value)


# -- bodies through one env ----------------------------------------------------------------------
def _episode(env: ExploreArenaEnv, robot, theta: np.ndarray) -> tuple:
    env.set_robot(robot)
    ev = rollout(env, Elman(theta, n_in=robot.n_sensors, n_out=robot.n_wheels), None, 40)
    return ev.fitness, ev.steps, tuple(ev.curve), tuple(ev.descriptor), env.robot_pose()


def test_a_swapped_in_body_runs_exactly_as_in_a_fresh_env():
    a, b = BODIES[1].decode(), BODIES[6].decode()
    rng = np.random.default_rng(3)
    theta_a = rng.normal(0, 1, elman_n_params(a.n_sensors, 8, a.n_wheels))
    theta_b = rng.normal(0, 1, elman_n_params(b.n_sensors, 8, b.n_wheels))
    fresh = ExploreArenaEnv("obstacles", robot=b, t_max=4.0)
    used = ExploreArenaEnv("obstacles", robot=a, t_max=4.0)
    try:
        want = _episode(fresh, b, theta_b)
        _episode(used, a, theta_a)
        got = _episode(used, b, theta_b)
        assert got == want
        assert used.action_space.shape == (b.n_wheels,)
        assert used.observation_space.shape == (b.n_sensors,)
        back = _episode(used, a, theta_a)
        assert back != got
        assert used.reset(options={"robot": b})[0].shape == (b.n_sensors,)
    finally:
        fresh.close()
        used.close()


# -- controllers sized by the body ---------------------------------------------------------------
def test_the_controller_size_follows_the_body():
    from gesp_evo.experiment.problems import get_problem

    cfg, _ = load_experiment(TWO_LEVEL, {"task.t_max": 20})
    problem = get_problem(cfg.task.model_dump(by_alias=True), cfg.direction)
    seen = set()
    for g in BODIES[:200]:
        body = problem.decode_body(g)
        space = problem.controller_space(body)
        assert space.size == elman_n_params(len(g.sensors), 8, len(g.wheels))
        assert problem.body_type(body) == g.body_type
        seen.add(space.size)
    assert len(seen) >= 10
    assert elman_n_params(2, 8, 4) == 171  # the default robot's network


def test_an_inherited_controller_keeps_the_shared_wheels_behaviour():
    parent, child = ArenaControllerSpace(2, 4), ArenaControllerSpace(3, 5)
    rng = np.random.default_rng(1)
    x = rng.normal(0, 1, parent.size)
    assert np.array_equal(inherit_controller(parent, x, parent), x)
    y = inherit_controller(parent, x, child)
    assert y.shape == (child.size,)
    net_p = Elman(parent.weights(x), n_in=2, n_out=4)
    net_c = Elman(child.weights(y), n_in=3, n_out=5)
    for _ in range(15):
        s = rng.uniform(0, 1, 3).astype(np.float32)
        out_p, out_c = net_p(s[:2]), net_c(s)
        assert np.allclose(out_c[:4], out_p, atol=1e-6)  # old wheels: the parent's commands
        assert out_c[4] == 0.0  # the new wheel starts idle
    smaller = inherit_controller(child, y, parent)
    assert np.array_equal(smaller, x)  # mapping back recovers the parent


# -- nested runs ---------------------------------------------------------------------------------
def _run(tmp_path: Path, config: Path, name: str, **over: object) -> Path:
    cfg, raw = load_experiment(config, {**TINY, **over})
    run_experiment(cfg, raw, tmp_path / name, progress=False)
    return tmp_path / name / "run.db"


def test_a_tiny_nested_arena_run_end_to_end(tmp_path):
    db = _run(tmp_path, TWO_LEVEL, "a", **{"nested.body_stopper.grace_fraction": 0.34})
    s = Store.open(db)
    try:
        bodies, inner = s.bodies(), s.inner_evaluations()
        best = s.best_genome()
        final = s.reevaluations("final")
    finally:
        s.close()
    assert len(bodies) == 2 + 4
    for b in bodies:
        g = genome_from_dict(b["genome"])
        mine = inner["body_id"] == b["evaluation_id"]
        assert mine.sum() == b["inner_evaluations"] == len(b["learning_curve"])
        assert inner["steps"][mine].sum() == b["steps"]
        if b["controller"] is not None:  # the inner learner searched the body's own dimension
            assert len(b["controller"]) == elman_n_params(len(g.sensors), 8, len(g.wheels))
    assert any(b["outcome"] == "stopped" for b in bodies)  # two-level stopping acted
    assert (inner["outcome"] == "stopped").any()  # so did GESP on inner evaluations
    assert best is not None and "controller" in best[1]
    assert best[0] == max(b["fitness"] for b in bodies if b["eligible"])
    # the stored body + controller re-run without stopping gives the training fitness exactly
    assert len(final) == 1 and final[0]["fitness"] == best[0]


@pytest.fixture
def body_tasks(monkeypatch) -> list:
    """Every ``BodyTask`` the nested level makes during the test, in order."""
    from gesp_evo.experiment import nested

    made: list = []
    real = nested.BodyTask

    def spy(*args, **kwargs):
        t = real(*args, **kwargs)
        made.append(t)
        return t

    monkeypatch.setattr(nested, "BodyTask", spy)
    return made


def test_the_archive_starts_a_body_from_the_best_controller_of_its_type(tmp_path, body_tasks):
    made = body_tasks
    db = _run(tmp_path, ARCHIVE, "archive", **{"budget.generations": 3})
    bodies = bodies_of(db)
    assert len(made) == len(bodies)
    archive: dict = {}
    used = 0
    for gen in sorted({b["generation"] for b in bodies}):
        rows = [(t, b) for t, b in zip(made, bodies, strict=True) if b["generation"] == gen]
        for t, b in rows:  # every body of a generation sees the archive as it stood before it
            key = genome_from_dict(b["genome"]).body_type
            want = archive.get(key)
            assert (t.init is None) == (want is None)
            if want is not None:
                assert t.init == want[1]
                used += 1
        for _, b in rows:  # then the generation's bodies enter it, in submission order
            key = genome_from_dict(b["genome"]).body_type
            if b["eligible"] and b["controller"] is not None and b["outcome"] != "failed":
                if key not in archive or b["fitness"] > archive[key][0]:
                    archive[key] = (b["fitness"], b["controller"])
    assert used >= 1, "no body of this run started from the archive"


@pytest.mark.slow
def test_archive_runs_are_identical_for_serial_and_two_processes(tmp_path):
    serial = result_rows(_run(tmp_path, ARCHIVE, "serial", **{"budget.generations": 2}))
    procs = result_rows(_run(tmp_path, ARCHIVE, "process", **{
        "budget.generations": 2, "executor.type": "process", "executor.workers": 2}))
    assert serial["bodies"] and serial["inner"]
    assert serial == procs
    plain = result_rows(_run(tmp_path, ARCHIVE, "random", **{"budget.generations": 2,
                                                        "nested.init": "random"}))
    assert plain["evaluations"][:2] == serial["evaluations"][:2]  # generation 0: no archive yet
    assert plain != serial  # later bodies started elsewhere


@pytest.mark.parametrize(
    "over, needle",
    [
        ({"task.genome.params": {"wheels": [2, 8]}},
         "task: genome.params.wheels: [min, max] must lie within 2-6"),
        ({"task.genome.params": {"sensors": [0, 2]}},
         "task: genome.params.sensors: [min, max] must lie within 1-4"),
        ({"task.genome.params": {"legs": 4}}, "unexpected keyword argument 'legs'"),
        ({"task.genome.type": "lsystem"}, "task: genome.type: 'lsystem' does not encode arena"),
        ({"task.genome": None}, "nested: task.genome: evolving arena bodies needs a body"),
        ({"nested": None}, "learner: a flat arena run learns controller vectors"),
    ],
)
def test_bad_nested_arena_config_is_one_line_exit_2_and_writes_nothing(tmp_path, over, needle):
    assert_run_refused(edited(TWO_LEVEL, over), tmp_path, needle)


def test_a_2d_task_refuses_the_wheeled_encoding_and_archive_needs_arena(tmp_path):
    from gesp_evo.errors import ConfigError

    with pytest.raises(ConfigError, match="'wheeled' encodes arena bodies, not 2D creatures"):
        load_experiment(ROOT / "configs" / "nested" / "lsystem_gesp.yaml",
                        {"task.genome.type": "wheeled"})
    with pytest.raises(ConfigError, match="nested.init: archive keys controllers by body type"):
        load_experiment(ROOT / "configs" / "nested" / "lsystem_gesp.yaml", {"nested.init": "archive"})


def test_genome_objects_validate_like_dicts():
    with pytest.raises(EncodingError, match="wheels: a wheeled body needs 2-6"):
        WheeledGenome(0.15, 0.1, (WheelGene("left", 0.0, 0.03),), (SensorGene(0.0, 0.0, 1.0),))
    with pytest.raises(EncodingError, match="wheels: this genome allows 4-4 wheels, got 2"):
        WheeledGenome(0.15, 0.1, (WheelGene("left", 0.0, 0.03), WheelGene("right", 0.0, 0.03)),
                      (SensorGene(0.0, 0.0, 1.0),), wheel_limits=(4, 4))
    rng = np.random.default_rng(0)
    limited = [WheeledGenome.random(rng, wheels=(4, 4), sensors=(2, 2)) for _ in range(5)]
    for g in limited:
        for _ in range(30):
            g = g.mutate(rng)
            assert g.body_type == (4, 2)


# -- pictures ------------------------------------------------------------------------------------
def test_arena_show_draws_a_body_and_a_run_s_best_body_with_its_coverage(tmp_path, monkeypatch):
    import matplotlib.image

    from gesp_evo.cli import main
    from gesp_evo.environments.arena import body_render
    from gesp_evo.experiment.replay import show_body

    genome = tmp_path / "body.json"
    genome.write_text(json.dumps(BODIES[2].to_dict()))
    assert main(["arena", "show", "obstacles", "--body", str(genome), "--out",
                 str(tmp_path / "g.png")]) == 0
    assert (tmp_path / "g.png").stat().st_size > 10_000
    db = _run(tmp_path, TWO_LEVEL, "run", **{"budget.generations": 1})
    s = Store.open(db)
    try:
        best = s.best_genome()
    finally:
        s.close()
    seen: dict = {}
    real = body_render.render_body_png

    def spy(robot, out_path, **kw):
        seen.update(kw, robot=robot)
        return real(robot, out_path, **kw)

    monkeypatch.setattr(body_render, "render_body_png", spy)
    out = show_body("obstacles", db.parent, tmp_path / "best.png")
    assert matplotlib.image.imread(out).shape[1] > 800  # body and arena side by side
    # the drawn episode is the run's best body with its controller: same coverage
    assert seen["robot"] == genome_from_dict(best[1]["genome"]).decode()
    assert int(np.count_nonzero(seen["visited"])) == round(best[0] * 64)
    assert len(seen["trajectory"]) == TINY["task.t_max"] + 1


@pytest.mark.parametrize(
    "edit, needle",
    [
        (lambda d: d.update(wheels=d["wheels"] + [d["wheels"][0]] * 6),
         "wheels: a wheeled body needs 2-6 wheels, got"),
        (lambda d: d["wheels"][0].update(radius=-0.03), "wheels[0].radius: must be within"),
        (lambda d: d.update(sensors=[]), "sensors: a wheeled body needs 1-4 sensors, got 0"),
    ],
)
def test_a_bad_body_file_is_one_line_exit_2_and_writes_nothing(tmp_path, edit, needle):
    d = json.loads(json.dumps(BODIES[0].to_dict()))
    edit(d)
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps(d))
    out = tmp_path / "x.png"
    r = subprocess.run([sys.executable, "-m", "gesp_evo.cli", "arena", "show", "obstacles",
                        "--body", str(bad), "--out", str(out)], capture_output=True, text=True,
                       timeout=60)
    assert r.returncode == 2
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and needle in lines[0], r.stderr
    assert not out.exists()


def test_the_narrow_gap_arena_rewards_a_narrow_body():
    """Driven straight at the gap, a narrow evolved body gets through; the default robot
    does not."""
    narrow = WheeledGenome(0.12, 0.08, tuple(WheelGene(s, u, 0.03) for u in (0.5, -0.5)
                                             for s in ("left", "right")),
                           (SensorGene(0.0, 0.0, 1.0),)).decode()
    reached = {}
    for name, robot in (("narrow", narrow), ("default", None)):
        env = ExploreArenaEnv("narrow_gap", robot=robot, t_max=6.0)
        try:
            env.reset(options={"start": (-0.3, 0.4, 0.0)})
            for _ in range(40):
                *_, info = env.step(np.ones(env.robot_spec.n_wheels, dtype=np.float32))
            reached[name] = info["position"][0]
        finally:
            env.close()
    assert reached["narrow"] > 0.3  # through the gap, into the east room
    assert reached["default"] < 0.0  # held at the dividing wall


def test_an_interrupted_archive_run_resumes_to_the_uninterrupted_store(tmp_path, monkeypatch):
    """The archive is rebuilt from the stored bodies on resume, so the resumed run starts its
    bodies from the same controllers as the run that was never interrupted."""
    from gesp_evo.experiment import body_learning

    over = {**TINY, "budget.generations": 3}
    cfg, raw = load_experiment(ARCHIVE, over)
    run_experiment(cfg, raw, tmp_path / "full", progress=False)
    real = body_learning.learn_body

    def dies_in_generation_2(t):
        if t.key[1] == 2 and t.key[2] == 1:
            raise KeyboardInterrupt
        return real(t)

    monkeypatch.setattr(body_learning, "learn_body", dies_in_generation_2)
    with pytest.raises(KeyboardInterrupt):
        run_experiment(cfg, raw, tmp_path / "cut", progress=False)
    monkeypatch.setattr(body_learning, "learn_body", real)
    run_experiment(cfg, raw, tmp_path / "cut", progress=False, resume=True)
    assert result_rows(tmp_path / "cut" / "run.db") == result_rows(tmp_path / "full" / "run.db")


def test_mu_plus_lambda_learns_the_controllers_instead_of_nipes(tmp_path):
    db = _run(tmp_path, TWO_LEVEL, "ml", **{
        "nested.learner": {"type": "mu_lambda", "mu": 2, "lambda": 2},
        "nested.body_stopper": None, "budget.generations": 1})
    bodies = bodies_of(db)
    assert len(bodies) == 2 and all(b["inner_evaluations"] == 6 for b in bodies)
    for b in bodies:
        g = genome_from_dict(b["genome"])
        assert len(b["controller"]) == elman_n_params(len(g.sensors), 8, len(g.wheels))
        assert max(abs(v) for v in b["controller"]) <= 1.0  # the (mu + lambda) box


def test_inherit_maps_the_parent_s_controller_onto_the_child(tmp_path, body_tasks):
    made = body_tasks
    db = _run(tmp_path, TWO_LEVEL, "inherit", **{"nested.init": "inherit",
                                                  "nested.body_stopper": None})
    bodies = bodies_of(db)
    by_genome = {json.dumps(b["genome"], sort_keys=True): b for b in bodies}
    inherited = [t for t in made if t.key[1] == 1 and t.init is not None]
    assert inherited, "no child body inherited a controller"
    parents = [b for b in bodies if b["generation"] == 0 and b["controller"] is not None]

    def space(genome):
        r = genome_from_dict(genome.to_dict() if hasattr(genome, "to_dict") else genome).decode()
        return ArenaControllerSpace(r.n_sensors, r.n_wheels)

    for t in inherited:
        g = t.genome
        assert len(t.init) == elman_n_params(len(g.sensors), 8, len(g.wheels))
        assert json.dumps(g.to_dict(), sort_keys=True) in by_genome
        # the start is one gen-0 parent's best controller, mapped onto the child's network
        assert any(np.array_equal(t.init, inherit_controller(space(p["genome"]), p["controller"],
                                                             space(g))) for p in parents)
    assert all(t.init is None for t in made if t.key[1] == 0)
