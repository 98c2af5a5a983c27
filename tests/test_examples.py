"""Every script in examples/ runs through the library API at a tiny budget (as a user runs it)."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def run(*args: str, cwd: Path) -> str:
    r = subprocess.run([sys.executable, *args], cwd=cwd, capture_output=True, text=True,
                       timeout=300)
    assert r.returncode == 0, r.stderr
    return r.stdout


def test_nested_example_then_read_store(tmp_path):
    out = run(str(ROOT / "examples" / "nested_experiment.py"), "--frames", "60000", "--inner", "6",
              "--out", str(tmp_path / "nested"), cwd=tmp_path)
    assert "bodies" in out and (tmp_path / "nested" / "run.db").is_file()
    text = run(str(ROOT / "examples" / "read_store.py"), str(tmp_path / "nested"), cwd=tmp_path)
    assert "nested:" in text and "learning curve ends at" in text


def test_custom_stopper_example_stops_evaluations(tmp_path):
    out = run(str(ROOT / "examples" / "custom_stopper.py"), "--steps", "8000", "--out",
              str(tmp_path / "cs"), cwd=tmp_path)
    n, stopped = out.split(" evaluations, ")[0], out.split(", ")[1].split(" stopped")[0]
    assert int(stopped) > 0 and int(stopped) <= int(n)


def test_nested_example_gives_its_body_stopper_from_python(tmp_path):
    import json
    import sqlite3

    run(str(ROOT / "examples" / "nested_experiment.py"), "--frames", "40000", "--inner", "4",
        "--no-gain", "0.5", "--out", str(tmp_path / "nested"), cwd=tmp_path)
    conn = sqlite3.connect(tmp_path / "nested" / "run.db")
    given = json.loads(conn.execute("SELECT value FROM meta WHERE key = 'given'").fetchone()[0])
    label = json.loads(conn.execute("SELECT value FROM meta WHERE key = 'stopper_label'")
                       .fetchone()[0])
    conn.close()
    assert given["body_stopper"]["object"] == "gesp_evo.stopping.body:NoGain"
    assert given["body_stopper"]["kwargs"] == {"ratio": 0.5}
    assert label == "gesp+body_no_gain"
