"""The skip-unless-present rule of tests/requirements.py: absent and CI unset -> skipped with the
install hint; absent and CI=true -> failed with the same hint; present -> handed over."""

from __future__ import annotations

import shutil
import sys

import pytest

from tests.requirements import require_module, require_program

HINT = "apt-get install chromium"


@pytest.fixture
def no_chromium(monkeypatch):
    monkeypatch.setattr(shutil, "which", lambda name: None)


@pytest.fixture
def no_mujoco(monkeypatch):
    monkeypatch.setitem(sys.modules, "mujoco", None)  # importing it now raises ImportError


@pytest.mark.parametrize("ci", [None, "", "false"])
def test_an_absent_program_outside_ci_skips_with_the_hint(no_chromium, monkeypatch, ci):
    if ci is None:
        monkeypatch.delenv("CI", raising=False)
    else:
        monkeypatch.setenv("CI", ci)
    with pytest.raises(pytest.skip.Exception) as e:
        require_program("chromium", "chromium-browser", hint=HINT)
    assert str(e.value) == "chromium is not installed (apt-get install chromium)"


@pytest.mark.parametrize("ci", ["true", "TRUE", "1"])
def test_an_absent_program_under_ci_fails_with_the_hint(no_chromium, monkeypatch, ci):
    monkeypatch.setenv("CI", ci)
    with pytest.raises(pytest.fail.Exception) as e:
        require_program("chromium", hint=HINT)
    assert str(e.value) == ("chromium is not installed (apt-get install chromium); "
                            "CI=true, so a test that cannot run is a failure")


def test_an_absent_extra_skips_or_fails_naming_the_install_command(no_mujoco, monkeypatch):
    monkeypatch.delenv("CI", raising=False)
    with pytest.raises(pytest.skip.Exception) as e:
        require_module("mujoco", extra="mujoco")
    assert str(e.value) == 'the mujoco extra is not installed (pip install -e ".[mujoco]")'
    monkeypatch.setenv("CI", "true")
    with pytest.raises(pytest.fail.Exception) as e:
        require_module("mujoco", extra="mujoco")
    assert str(e.value).startswith('the mujoco extra is not installed (pip install -e ".[mujoco]")')


def test_what_is_present_is_handed_over_under_ci_or_not(monkeypatch):
    monkeypatch.setenv("CI", "true")
    monkeypatch.setattr(shutil, "which", lambda name: f"/opt/bin/{name}" if name == "b" else None)
    assert require_program("a", "b", hint=HINT) == "/opt/bin/b"  # the first one found
    assert require_module("json", extra="none") is sys.modules["json"]
