"""The wheel carries the compiled servo loop, and an install of it runs that loop.

Builds the wheel from this checkout (``pip wheel . --no-deps``), installs it with ``--no-deps``
into a fresh venv outside the checkout, and from a directory outside the checkout, with
PYTHONPATH unset and no compiler on PATH, runs one 2D episode that must run in the compiled loop.
Skipped with the reason where no C compiler can build the wheel; under CI (``CI=true``) that is a
failure.

The heavy dependencies are not installed again (no network): the new venv reads them from the
environment the tests run in, through a ``.pth`` file naming that environment's site-packages
directories. Not ``--system-site-packages``: made from inside a virtual environment, that flag
reaches the *base* interpreter's packages, which a fresh machine does not have (the test then
passed only where earlier installs had filled the base). A directory named in a ``.pth`` file
is added to ``sys.path`` without reading the ``.pth`` files inside it, so the checkout's
editable install (a ``.pth`` finder there) stays invisible and only the wheel provides
``gesp_evo``; the test checks both.
"""

from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import sysconfig
import textwrap
from pathlib import Path

import pytest

from tests.requirements import missing

ROOT = Path(__file__).resolve().parents[1]

#: the one-episode evaluation the installed package must run in its compiled loop
EPISODE = textwrap.dedent("""
    import gymnasium as gym
    import gesp_evo
    import gesp_evo.environments  # registers the gym ids
    from gesp_evo.environments.modular2d import COMPILED_LOOP
    print(gesp_evo.__file__)
    env = gym.make("gesp_evo/Modular2D-v0", t_max=200).unwrapped
    env.reset(seed=0)
    assert COMPILED_LOOP and env.runs_compiled, "the Python fallback runs"
    steps, done = 0, False
    while not done:
        _, _, terminated, truncated, info = env.step(None)
        steps, done = steps + 1, terminated or truncated
    print(steps, repr(info["objective"]))
""")


def _compiler() -> str | None:
    cc = (sysconfig.get_config_var("CC") or "cc").split()[0]
    return shutil.which(cc)


def _dependency_dirs() -> list[str]:
    """The site-packages directories of the environment the tests run in (the venv's, or the
    base interpreter's where the tests run outside a venv): where the dependencies are."""
    paths = sysconfig.get_paths()
    return sorted({paths["purelib"], paths["platlib"]})


def _venv_reading(venv: Path, dirs: list[str]) -> Path:
    """A fresh venv that sees its own packages and ``dirs``, nothing of the base interpreter."""
    subprocess.run([sys.executable, "-m", "venv", str(venv)], check=True)
    python = venv / ("Scripts" if os.name == "nt" else "bin") / "python"
    site = subprocess.run([str(python), "-c", "import sysconfig; print(sysconfig.get_paths()['purelib'])"],
                          check=True, capture_output=True, text=True).stdout.strip()
    (Path(site) / "gesp_evo_test_dependencies.pth").write_text("".join(f"{d}\n" for d in dirs))
    return python


#: where a venv's interpreter imports from, and where it finds a dependency
SEES = ("import json, sys, importlib.util as u; "
        "print(json.dumps([[p for p in sys.path if p], u.find_spec('gymnasium').origin]))")


def _real(path: str) -> str:
    return str(Path(path).resolve())


def _require_compiler() -> None:
    if _compiler() is None:
        missing("no C compiler on PATH: the wheel cannot build the compiled servo loop "
                "(apt-get install gcc)")


@pytest.mark.slow
def test_the_installed_wheel_runs_the_compiled_loop(tmp_path: Path):
    _require_compiler()
    dist, venv, elsewhere = tmp_path / "dist", tmp_path / "venv", tmp_path / "elsewhere"
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
    env["GESP_EVO_REQUIRE_COMPILED"] = "1"  # a wheel without the loop fails here, not later
    subprocess.run([sys.executable, "-m", "pip", "wheel", str(ROOT), "--no-deps",
                    "--no-build-isolation", "-q", "-w", str(dist)],
                   check=True, env=env, cwd=tmp_path, capture_output=True)
    (wheel,) = dist.glob("gesp_evo-*.whl")
    assert "-cp3" in wheel.name, f"{wheel.name} is not a binary wheel"
    dirs = _dependency_dirs()
    python = _venv_reading(venv, dirs)
    path, gymnasium = json.loads(subprocess.run(
        [str(python), "-c", SEES], cwd=tmp_path, env=env, capture_output=True, text=True,
        check=True).stdout)
    base_site = sysconfig.get_paths(vars={"base": sys.base_prefix, "platbase": sys.base_prefix})
    outside = {_real(base_site["purelib"]), _real(base_site["platlib"])} - {_real(d) for d in dirs}
    assert not {_real(p) for p in path} & outside, f"the venv reaches the base's packages: {path}"
    assert any(Path(gymnasium).resolve().is_relative_to(_real(d)) for d in dirs), gymnasium
    subprocess.run([str(python), "-m", "pip", "install", "--no-deps", "-q", str(wheel)],
                   check=True, env=env, capture_output=True)
    elsewhere.mkdir()
    bare = {**env, "PATH": str(python.parent)}  # no compiler, nothing of the checkout
    bare.pop("GESP_EVO_REQUIRE_COMPILED")
    r = subprocess.run([str(python), "-c", EPISODE], cwd=elsewhere, env=bare,
                       capture_output=True, text=True, timeout=120)
    assert r.returncode == 0, r.stderr
    where, result = r.stdout.splitlines()[-2:]
    assert Path(where).resolve().is_relative_to(venv.resolve()), where  # the wheel, not a checkout
    here = subprocess.run([sys.executable, "-c", EPISODE], cwd=ROOT, capture_output=True,
                          text=True, check=True).stdout.splitlines()[-1]
    assert result == here  # the same episode, to the last bit, as this checkout runs it
    assert result.split()[0] == "200"
    assert "Python servo loop" not in r.stderr  # no fallback warning
    version = subprocess.run([str(python.parent / "gesp-evo"), "--version"], cwd=elsewhere,
                             env=bare, capture_output=True, text=True, check=True)
    from gesp_evo import __version__

    assert version.stdout.strip() == f"gesp-evo {__version__}"


def test_the_python_fallback_says_so_once_per_process(monkeypatch, caplog):
    from gesp_evo.environments.modular2d import chipmunk, servo
    from gesp_evo.environments.modular2d import env as world

    monkeypatch.setattr(servo, "COMPILED", False)  # as in an install built without a compiler
    monkeypatch.setattr(chipmunk, "_FALLBACK_WARNED", False)
    for seed in (0, 1):
        e = world.Modular2DEnv(t_max=5)
        e.reset(seed=seed)
        assert not e.runs_compiled
        e.close()
    warnings = [r for r in caplog.records if "Python servo loop" in r.getMessage()]
    assert len(warnings) == 1 and warnings[0].levelname == "WARNING"
    assert "binary wheel" in warnings[0].getMessage()
    assert "\n" not in warnings[0].getMessage()
