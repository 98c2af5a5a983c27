"""The example plugin package (examples/plugins/: MuJoCo walker bodies, an Optuna-pruner body
stopper and the OpenAI-ES learner) installed into a fresh venv and used from outside the checkout.

Installed, it is found through its ``gesp_evo.plugins`` entry point alone: its configs run
nested evolutions (2D creatures with OpenAI-ES inside; Hopper bodies with CMA-ES inside), GESP
on the inner evaluations and MedianPruner on the bodies' learning curves; the serial store
equals the process(2) store (its configs pickle into spawned workers), a run killed and resumed
equals the uninterrupted one, ``gesp-evo schema`` shows its fields, and a wrong field, an
unknown plugin and a plugin that raises are one line, exit 2.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import sysconfig
from pathlib import Path

import pytest

from tests.requirements import require_module
from tests.store_dumps import resolved_rows as dump

ROOT = Path(__file__).resolve().parents[1]
PACKAGE = ROOT / "examples" / "plugins"


def _venv(tmp: Path) -> Path:
    """A venv that sees the test environment's packages (a .pth, as tests/test_wheel.py does)
    and the plugin package installed into it (a copy: nothing is read from the checkout)."""
    venv = tmp / "venv"
    subprocess.run([sys.executable, "-m", "venv", str(venv)], check=True)
    python = venv / "bin" / "python"
    site = subprocess.run([str(python), "-c", "import sysconfig; "
                           "print(sysconfig.get_paths()['purelib'])"],
                          check=True, capture_output=True, text=True).stdout.strip()
    paths = sysconfig.get_paths()
    dirs = sorted({paths["purelib"], paths["platlib"]})
    # addsitedir, not a bare path: the directories' own .pth files (gesp-evo's editable
    # install) are read too
    (Path(site) / "gesp_evo_test_dependencies.pth").write_text(
        "".join(f"import site; site.addsitedir({d!r})\n" for d in dirs))
    # with its dependencies: optuna comes from the registry where the test environment lacks it
    r = subprocess.run([str(python), "-m", "pip", "install", "-q", "--no-build-isolation",
                        str(PACKAGE)], cwd=tmp, capture_output=True, text=True, timeout=600)
    assert r.returncode == 0, r.stderr
    return python


# one worker runs them all: the venv with the package installed is built once, not on every
# pytest-xdist worker that gets one of its tests
pytestmark = pytest.mark.xdist_group("plugin_package")


@pytest.fixture(scope="module")
def installed(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("plugin")
    python = _venv(tmp)
    elsewhere = tmp / "elsewhere"
    elsewhere.mkdir()
    configs = Path(subprocess.run(
        [str(python), "-c", "import gesp_evo_extras, pathlib; print(pathlib.Path("
         "gesp_evo_extras.__file__).parent / 'configs')"],
        cwd=elsewhere, check=True, capture_output=True, text=True).stdout.strip())
    assert not configs.is_relative_to(ROOT), configs  # the installed copy
    return python, elsewhere, str(configs / "lsystem_es_optuna.yaml")


#: the package's configs: 2D creatures (OpenAI-ES inside), MuJoCo Hopper bodies (CMA-ES inside)
CONFIGS = ["lsystem_es_optuna.yaml", "hopper_gesp_optuna.yaml"]


def _config(installed, name: str) -> str:
    if name.startswith("hopper"):
        require_module("mujoco", extra="mujoco")
    return str(Path(installed[2]).with_name(name))


def _cli(installed, *args: str, env: dict[str, str] | None = None
         ) -> subprocess.CompletedProcess[str]:
    python, elsewhere, _ = installed
    environ = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH",
                                                                "GESP_EVO_TEST_FAULTS")}
    return subprocess.run([str(python), "-m", "gesp_evo.cli", *args], cwd=elsewhere,
                          env={**environ, **(env or {})}, capture_output=True, text=True,
                          timeout=600)


@pytest.mark.parametrize("name", CONFIGS)
def test_its_configs_run_serial_and_process_alike(installed, name):
    _, elsewhere, _ = installed
    config = _config(installed, name)
    for out, extra in (("serial", []), ("process", ["--workers", "2"])):
        r = _cli(installed, "run", config, "--out", f"{name}-{out}", "--quiet", *extra)
        assert r.returncode == 0, r.stderr
    serial = dump(elsewhere / f"{name}-serial" / "run.db")
    assert serial == dump(elsewhere / f"{name}-process" / "run.db")
    outcomes = {row[5] for row in serial["evaluations"]}
    stopped_by = {row[6] for row in serial["evaluations"]}
    assert "stopped" in outcomes and "optuna" in stopped_by  # bodies the pruner halted


@pytest.mark.parametrize("name", CONFIGS)
def test_killed_and_resumed_it_writes_the_uninterrupted_store(installed, name):
    _, elsewhere, _ = installed
    config = _config(installed, name)
    whole = elsewhere / f"{name}-whole"
    assert _cli(installed, "run", config, "--out", str(whole), "--quiet").returncode == 0
    once = elsewhere / f"{name}-once"
    once.mkdir()
    every = 11 if name.startswith("lsystem") else 47  # a few kills in either run
    faults = {"GESP_EVO_TEST_FAULTS": json.dumps({"kill_every": every, "once_dir": str(once)})}
    cut = elsewhere / f"{name}-cut"
    r = _cli(installed, "run", config, "--out", str(cut), "--quiet", env=faults)
    assert r.returncode == -9, r.stderr
    for _ in range(20):  # every inner seed = 0 mod `every` kills once
        r = _cli(installed, "resume", str(cut), "--quiet", env=faults)
        if r.returncode == 0:
            break
        assert r.returncode == -9, r.stderr
    assert r.returncode == 0
    assert len(list(once.iterdir())) >= 1
    assert dump(cut / "run.db") == dump(whole / "run.db")


def test_schema_shows_its_fields_without_a_flag(installed):
    r = _cli(installed, "schema")
    assert r.returncode == 0, r.stderr
    defs = json.loads(r.stdout)["$defs"]
    assert defs["OptunaConfig"]["properties"]["pruner"]["default"] == "MedianPruner"
    assert defs["OpenaiEsConfig"]["properties"]["popsize"]["multipleOf"] == 2
    assert defs["WalkerTask"]["properties"]["model"]["const"] == "hopper"


def test_a_wrong_field_an_unknown_plugin_and_a_raising_one_are_one_line(installed):
    _, elsewhere, config = installed
    (elsewhere / "broken_plugin.py").write_text("import optuna\nraise ImportError('half')\n")
    cases = [
        (["run", config, "--set", "nested.learner.popsize=many"],
         "nested.learner.popsize: Input should be a valid integer, unable to parse string as "
         "an integer"),
        (["run", config, "--set", "nested.learner.popsize=3"],
         "nested.learner.popsize: Input should be a multiple of 2"),
        (["run", config, "--plugin", "gesp_evo_nowhere"],
         "--plugin: no module named 'gesp_evo_nowhere'"),
        (["run", config, "--plugin", "broken_plugin"],
         "--plugin: broken_plugin raised on import: ImportError: half"),
    ]
    for args, says in cases:
        r = _cli(installed, *args, "--quiet", env={"PYTHONPATH": str(elsewhere)})
        assert r.returncode == 2, r.stderr
        lines = r.stderr.splitlines()
        assert len(lines) == 1 and lines[0].startswith("gesp-evo: error: "), r.stderr
        assert lines[0].endswith(says), lines[0]
    assert not (elsewhere / "runs").exists()


def test_the_best_walkers_gif(installed):
    _, elsewhere, _ = installed
    config = _config(installed, "hopper_gesp_optuna.yaml")
    run = elsewhere / "gif-run"
    assert _cli(installed, "run", config, "--out", str(run), "--quiet",
                "--set", "budget.generations=1").returncode == 0
    python = installed[0]
    r = subprocess.run([str(python), "-m", "gesp_evo_extras.gif", str(run), "--out", "best.gif",
                        "--steps", "40"], cwd=elsewhere, capture_output=True, text=True,
                       timeout=300, env={**os.environ, "MUJOCO_GL": "egl"})
    assert r.returncode == 0, r.stderr
    from PIL import Image

    with Image.open(elsewhere / "best.gif") as gif:
        assert gif.n_frames >= 2 and gif.size == (320, 240)
    # and in the report: the world from outside draws its best walker there (Problem.picture)
    r = _cli(installed, "report", str(run), "--out", str(elsewhere / "report"),
             "--gif-frames", "40", env={"MUJOCO_GL": "egl"})
    assert r.returncode == 0, r.stderr
    page = (elsewhere / "report" / "report.md").read_text()
    shown = [line for line in page.splitlines() if "![best body](" in line]
    assert len(shown) == 1 and shown[0].endswith(".gif)"), page
    with Image.open(elsewhere / "report" / shown[0].split("](")[1][:-1]) as gif:
        assert gif.n_frames >= 2 and gif.size == (320, 240)
