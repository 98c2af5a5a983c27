"""The README's examples run as printed, so the README cannot drift from the code.

Every fenced block of the README is taken up here, by language:

- ``python``: executed; when a ``text`` block follows it, that is what it must print;
- ``yaml``: an arena file (it has ``walls``/``obstacles``/``start``) is loaded and driven for a
  few steps; an experiment config (it has ``task``) is run as printed, its step budget cut to
  ``YAML_STEPS`` if larger;
- ``bash``: every command is run in order, in a scratch directory holding a copy of
  ``configs/``, through the ``gesp-evo`` entry point (in-process). Commands whose printed budget
  takes minutes or hours get smaller budgets appended (``SMALL``: later ``--set`` values win),
  suites run on their first seed only, and animations are 40 frames long (``--frames``,
  ``--gif-frames``); everything else (output paths, flags) is as printed.
  The run that ``gesp-evo resume`` later continues is interrupted after its first generation,
  as Ctrl-C would, so the resume does real work. ``pip install`` is not re-run, and the test
  command is checked to be exactly what ``.ci/run`` runs.

A README command this file does not know (a new config without a small budget, a new
subcommand) fails the test: decide how it is checked and add it here.
"""

from __future__ import annotations

import contextlib
import io
import shlex
import shutil
import tomllib
from pathlib import Path

import numpy as np
import pytest
import yaml

from tests.doc_blocks import fenced_blocks, shell_lines

ROOT = Path(__file__).resolve().parents[1]
README = ROOT / "README.md"

#: The step budget of a README config run by this file (the nested example's 150 000 take half a
#: minute; budgets are checked between generations, so this still runs a whole first one).
YAML_STEPS = 20000

#: Overrides appended to ``gesp-evo run/compare CONFIG`` so that each command takes seconds.
_SUITE_SMALL = ["--set", "budget.steps=1", "--set", "learner.population=4",
                "--set", "task.t_max=500", "--set", "task.reeval_t_max=100"]
SMALL: dict[str, list[str]] = {
    # two generations (one before the interruption, one for the resume), short episodes
    "configs/modular2d/lsystem_gesp.yaml": [
        "--set", "budget.generations=2", "--set", "learner.population=4",
        "--set", "task.t_max=1000", "--set", "task.reeval_t_max=100"],
    "configs/classic/pendulum_gesp.yaml": [
        "--set", "budget.steps=2000", "--set", "reevaluate.final_episodes=1"],
    "configs/arena/hard_race_nipes_gesp.yaml": [
        "--set", "budget.steps=300", "--set", "learner.popsize=3"],
    "configs/suites/quickstart.yaml": _SUITE_SMALL,
    "configs/suites/lsystem_stoppers.yaml": _SUITE_SMALL,
    # every task of the sweep: one generation of short episodes
    "configs/suites/tgrace_sweep.yaml": ["--set", "budget.steps=600", "--set", "task.t_max=300",
                                         "--set", "reevaluate.each_generation=false"],
    "configs/nested/lsystem_gesp_two_level.yaml": [
        "--set", "budget.generations=2", "--set", "learner.mu=2", "--set", "learner.lambda=2",
        "--set", "nested.budget.evaluations=4", "--set", "task.t_max=600",
        "--set", "reevaluate.final_episodes=0"],
    "configs/nested/arena_obstacles_gesp_two_level.yaml": [
        "--set", "budget.generations=1", "--set", "learner.mu=2", "--set", "learner.lambda=2",
        "--set", "nested.budget.evaluations=4", "--set", "nested.learner.popsize=3",
        "--set", "task.t_max=30", "--set", "reevaluate.final_episodes=0"],
    "configs/suites/nested_stoppers.yaml": [
        "--set", "budget.generations=1", "--set", "learner.mu=2", "--set", "learner.lambda=2",
        "--set", "nested.budget.evaluations=3", "--set", "task.t_max=300",
        "--set", "reevaluate.final_episodes=0"],
}


BLOCKS = fenced_blocks(README.read_text(encoding="utf-8"))


def test_the_readme_has_the_examples_this_file_checks():
    langs = [lang for lang, _ in BLOCKS]
    assert langs.count("bash") >= 2 and "python" in langs and langs.count("yaml") >= 2, langs
    assert set(langs) <= {"bash", "python", "text", "yaml"}, f"unchecked block kind in {langs}"


def test_quick_start_is_two_commands_and_the_second_is_what_ci_runs():
    quick = shell_lines(BLOCKS[0][1])
    assert BLOCKS[0][0] == "bash" and len(quick) == 2, quick
    ci_lines = (ROOT / ".ci" / "run").read_text().splitlines()
    ci = [line for line in ci_lines if line.startswith("pip install")]
    assert len(ci) == 1, ci_lines
    # .ci/run only adds -q (quiet) to pip
    assert quick[1] == ci[0].replace("pip install -q ", "pip install "), (quick[1], ci[0])


def test_python_examples_print_what_the_readme_shows():
    checked = 0
    for k, (lang, body) in enumerate(BLOCKS):
        if lang != "python":
            continue
        out = io.StringIO()
        with contextlib.redirect_stdout(out):
            exec(compile(body, f"README.md python block {k}", "exec"), {"__name__": "__readme__"})
        if k + 1 < len(BLOCKS) and BLOCKS[k + 1][0] == "text":
            assert out.getvalue() == BLOCKS[k + 1][1]
        checked += 1
    assert checked >= 1


def _yaml_blocks() -> list[dict]:
    return [yaml.safe_load(body) for lang, body in BLOCKS if lang == "yaml"]


@pytest.mark.slow
@pytest.mark.parametrize("index", range(len(_yaml_blocks())))
def test_yaml_examples_load_and_run(index, tmp_path, monkeypatch):
    import gymnasium as gym

    import gesp_evo.environments  # noqa: F401  (registers the envs)
    from gesp_evo.cli import main
    from gesp_evo.environments.arena import load_arena

    data = _yaml_blocks()[index]
    body = [b for lang, b in BLOCKS if lang == "yaml"][index]
    monkeypatch.chdir(tmp_path)
    if "task" in data:  # an experiment config: run it as printed, at a step budget of seconds
        path = tmp_path / f"{data.get('name', 'experiment')}.yaml"
        path.write_text(body)
        steps = data.get("budget", {}).get("steps", 0)
        small = ["--set", f"budget.steps={YAML_STEPS}"] if steps > YAML_STEPS else []
        assert main(["run", str(path), "--out", str(tmp_path / "run"), "--quiet", *small]) == 0
        assert (tmp_path / "run" / "run.db").is_file()
    elif {"walls", "obstacles", "start"} & set(data):  # an arena file
        path = tmp_path / f"{data.get('name', 'arena')}.yaml"
        path.write_text(body)
        arena = load_arena(path)
        assert len(arena.walls) == len(data.get("walls", ()))
        assert len(arena.obstacles) == len(data.get("obstacles", ()))
        env = gym.make("gesp_evo/ExploreArena-v0", arena=str(path))
        try:
            env.reset(seed=0)
            for _ in range(5):
                *_, info = env.step(np.ones(env.action_space.shape, dtype=np.float32))
            assert 0 < info["objective"] <= 1
        finally:
            env.close()
    else:
        pytest.fail(f"README yaml block {index} is neither an experiment nor an arena: {data}")


def _commands() -> list[str]:
    """Every command of the README's bash blocks, ``a && b`` split, in order."""
    out = []
    for lang, body in BLOCKS:
        if lang == "bash":
            for line in shell_lines(body):
                out.extend(part.strip() for part in line.split("&&"))
    return out


def _first_seed_only(suite: Path) -> None:
    data = yaml.safe_load(suite.read_text())
    data["seeds"] = data["seeds"][:1]
    suite.write_text(yaml.safe_dump(data, sort_keys=False))


@pytest.mark.slow
def test_shell_examples_run(tmp_path, monkeypatch, capsys):
    from gesp_evo.cli import main
    from gesp_evo.experiment.store import Store

    shutil.copytree(ROOT / "configs", tmp_path / "configs")
    monkeypatch.chdir(tmp_path)
    commands = _commands()
    resumed = {shlex.split(c)[2] for c in commands if c.startswith("gesp-evo resume ")}
    ran = []
    for command in commands:
        if command.startswith("pip install"):
            extras = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"][
                "optional-dependencies"]
            allowed = {"pip install -e ."} | {f'pip install -e ".[{x}]"' for x in extras}
            assert command in allowed, command
            continue
        if command in ("python -m mypy", "python -m pytest -q"):
            continue  # the CI command, checked against .ci/run above
        argv = shlex.split(command)
        assert argv[0] == "gesp-evo", f"README command not covered by this test: {command}"
        args = argv[1:]
        sub = args[0]
        if "--ray" in args:
            continue  # needs a cluster: test_the_cluster_example_runs_on_a_local_cluster
        if sub in ("run", "compare"):
            target = args[1]
            assert target in SMALL, f"{command}: add a small budget for {target} to SMALL"
            args += SMALL[target]
            if sub == "compare":
                _first_seed_only(tmp_path / target)
        elif sub == "replay":
            args += ["--frames", "40"]
        elif sub not in ("report", "resume", "arena", "shadow"):
            pytest.fail(f"README command not covered by this test: {command}")
        if sub in ("compare", "report"):
            args += ["--gif-frames", "40"]  # the default GIFs (whole episodes, 301 images): seconds each
        out = args[args.index("--out") + 1] if "--out" in args else None
        if sub == "run" and out in resumed:
            # interrupt after the first generation, as Ctrl-C would, so `resume` has work to do
            original = Store.write_generation
            calls = []

            def interrupted(self, *a, _original=original, _calls=calls, **kw):
                _original(self, *a, **kw)
                _calls.append(1)
                raise KeyboardInterrupt

            monkeypatch.setattr(Store, "write_generation", interrupted)
            assert main(args + ["--quiet"]) == 130, command
            monkeypatch.setattr(Store, "write_generation", original)
            store = Store.open(tmp_path / out)
            try:
                assert store.meta()["status"] == "interrupted"
            finally:
                store.close()
        else:
            quiet = ["--quiet"] if sub in ("run", "compare", "resume") else []
            code = main(args + quiet)
            err = capsys.readouterr().err
            assert code == 0, f"{command}: exit {code}: {err}"
        ran.append(sub)
        if sub == "compare":
            suite_out = tmp_path / "runs" / Path(args[1]).stem
            assert (suite_out / "report" / "report.md").is_file()
            assert (suite_out / "report" / "attainment.png").is_file()
        if sub == "resume":
            store = Store.open(tmp_path / args[1])
            try:
                assert store.meta()["status"] == "done"
                assert store.last_checkpoint()[0] == 1  # the resumed second generation
            finally:
                store.close()
        if sub == "shadow":  # the replay wrote its table and plot beside the run
            written = list((tmp_path / args[1] / "shadow").iterdir())
            assert any(p.suffix == ".png" for p in written), written
        if sub in ("replay", "arena"):
            for flag in ("--out", "--snapshot"):
                if flag in args:
                    assert (tmp_path / args[args.index(flag) + 1]).stat().st_size > 0
    # the quick start's compare and every subcommand the README shows were exercised
    assert {"run", "compare", "report", "resume", "replay", "arena"} <= set(ran), ran
    assert (tmp_path / "runs" / "quickstart" / "report" / "report.md").is_file()


@pytest.mark.slow
@pytest.mark.xdist_group("ray")
def test_the_cluster_example_runs_on_a_local_cluster(tmp_path, monkeypatch):
    """The README's ``compare --ray auto`` command, as printed (small budgets, one seed),
    against a 2-CPU Ray cluster started here; ``auto`` finds it through RAY_ADDRESS."""
    from tests.requirements import require_module

    ray = require_module("ray", extra="ray")
    from ray.cluster_utils import Cluster

    if ray.is_initialized():  # a local instance an earlier test of this worker left running
        ray.shutdown()

    from gesp_evo.cli import main

    commands = [c for c in _commands() if c.startswith("gesp-evo compare") and "--ray" in c]
    assert commands, "the README shows no cluster command"
    shutil.copytree(ROOT / "configs", tmp_path / "configs")
    monkeypatch.chdir(tmp_path)
    monkeypatch.setenv("GESP_EVO_SCRATCH", str(tmp_path / "scratch"))  # the nodes' "local disk"
    cluster = Cluster(initialize_head=True, head_node_args={"num_cpus": 2})
    try:
        monkeypatch.setenv("RAY_ADDRESS", cluster.address)
        for command in commands:
            args = shlex.split(command)[1:]
            _first_seed_only(tmp_path / args[1])
            args += SMALL[args[1]] + ["--gif-frames", "40", "--quiet"]
            assert main(args) == 0, command
            out = tmp_path / args[args.index("--out") + 1]
            assert (out / "report" / "report.md").is_file()
            assert len(list(out.glob("*/run.db"))) == 9  # 3 encodings x 3 stoppers, one seed
    finally:
        cluster.shutdown()
