"""Top-down PNGs of arenas (what ``gesp-evo arena show`` writes)."""

from __future__ import annotations

import numpy as np
import pytest
from PIL import Image

from gesp_evo.environments.arena.env import ExploreArenaEnv
from gesp_evo.environments.arena.render import render_arena_png
from gesp_evo.environments.arena.spec import shipped_dir
from gesp_evo.errors import ArenaSpecError

CONFIG_DIR = shipped_dir()  # the one copy of each shipped arena (package data)


@pytest.mark.parametrize("path", sorted(CONFIG_DIR.glob("*.yaml")), ids=lambda p: p.stem)
def test_png_of_every_arena(path, tmp_path):
    out = render_arena_png(path, tmp_path / "sub" / f"{path.stem}.png", dpi=40)
    assert out.is_file()
    with Image.open(out) as img:
        assert img.format == "PNG" and min(img.size) > 100


def test_png_with_trajectory_and_visited(tmp_path):
    env = ExploreArenaEnv("hard_race", t_max=3.0)
    try:
        obs, info = env.reset()
        traj = [info["position"]]
        for _ in range(env.max_steps):
            obs, _, _, _, info = env.step(np.ones(4))
            traj.append(info["position"])
        plain = render_arena_png("hard_race", tmp_path / "plain.png", dpi=40)
        drawn = render_arena_png("hard_race", tmp_path / "drawn.png", np.array(traj),
                                 visited=info["descriptor"], dpi=40)
    finally:
        env.close()
    a = np.asarray(Image.open(plain).convert("RGB"), dtype=int)
    b = np.asarray(Image.open(drawn).convert("RGB"), dtype=int)
    assert a.shape == b.shape and np.abs(a - b).sum() > 0


def test_png_bad_input(tmp_path):
    with pytest.raises(ArenaSpecError):
        render_arena_png("nosuch", tmp_path / "x.png")
    with pytest.raises(ValueError, match="trajectory"):
        render_arena_png("obstacles", tmp_path / "x.png", np.zeros(5))


def test_cli_arena_show_renders_any_file_and_rejects_bad_ones(tmp_path, capsys):
    from gesp_evo.cli import main

    out = tmp_path / "arena.png"
    assert main(["arena", "show", str(CONFIG_DIR / "hard_race.yaml"), "--out", str(out)]) == 0
    assert out.read_bytes()[:4] == b"\x89PNG"
    bad = tmp_path / "bad.yaml"
    bad.write_text("size: -1\ngrid: 8\n")
    assert main(["arena", "show", str(bad), "--out", str(tmp_path / "x.png")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "size" in err[0] and not (tmp_path / "x.png").exists()
