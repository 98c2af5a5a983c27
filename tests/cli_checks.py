"""Shared checks for the command line: a bad config is one line on stderr, exit 2, nothing
written."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path
from typing import Any

import yaml


def edited(config: Path, over: dict[str, Any]) -> dict[str, Any]:
    """The config file's data with dotted keys set (``{"nested.budget.evaluations": 3}``);
    missing parents are created."""
    data = yaml.safe_load(config.read_text())
    for key, value in over.items():
        node = data
        *head, last = key.split(".")
        for part in head:
            node = node.setdefault(part, {})
        node[last] = value
    return data


def assert_run_refused(data: dict[str, Any], tmp_path: Path, needle: str) -> None:
    """``gesp-evo run`` on ``data`` exits 2 with one stderr line holding ``needle`` and leaves
    no output directory."""
    bad = tmp_path / "bad.yaml"
    bad.write_text(yaml.safe_dump(data))
    out = tmp_path / "out"
    r = subprocess.run([sys.executable, "-m", "gesp_evo.cli", "run", str(bad), "--out", str(out)],
                       capture_output=True, text=True, timeout=60, cwd=tmp_path,
                       env={**os.environ, "COLUMNS": "200"})
    assert r.returncode == 2, r.stderr
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and needle in lines[0], r.stderr
    assert not out.exists()
