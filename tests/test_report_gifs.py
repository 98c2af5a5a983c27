"""The report's creature GIFs show the whole walk: every k-th frame so that a whole episode fits
the same number of images, its last image the episode's end, and the page says how fast."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from PIL import Image

from gesp_evo.analysis.report import write_report
from gesp_evo.environments.modular2d.env import Modular2DEnv
from gesp_evo.environments.modular2d.random_bodies import random_body
from gesp_evo.experiment.config import load_experiment
from gesp_evo.experiment.runner import run_experiment
from gesp_evo.experiment.video import GIF_IMAGES, speedup, walk, walk_stride

ROOT = Path(__file__).resolve().parents[1]


def test_the_stride_fits_a_whole_episode_in_the_gifs_images_and_says_its_speed():
    assert GIF_IMAGES == 300
    assert walk_stride(4800) == 16 and speedup(16) == 8.0  # 300 images, 12 s at 25 frames/s
    assert walk_stride(4801) == 17
    assert walk_stride(1200) == 4 and speedup(4) == 2.0
    assert walk_stride(600) == 2 and speedup(2) == 1.0  # real time: every 2nd of 50 frames/s
    assert walk_stride(40) == 2


def test_a_whole_4800_frame_walk_ends_where_the_episode_ends():
    body = random_body(np.random.default_rng(4), 5)
    drawn = walk(body, "rough_seed4", frames=4800, every=walk_stride(4800), size=(48, 32))
    assert drawn.t == list(range(0, 4801, 16)) and len(drawn.images) == 301
    env = Modular2DEnv(body, "rough_seed4", mode="test", t_max=4800)
    env.reset()
    for _ in range(4800):
        env.step(0)
    assert drawn.x[-1] == float(env.root_x)  # the last image is the episode's final x
    assert drawn.x[-1] != drawn.x[0]
    env.close()


def test_the_last_frame_is_drawn_even_off_the_stride():
    body = random_body(np.random.default_rng(4), 5)
    assert walk(body, "flat", frames=50, every=16, size=(48, 32)).t == [0, 16, 32, 48, 50]


@pytest.fixture(scope="module")
def short_run(tmp_path_factory) -> Path:
    """One L-System run of one generation with 1200-frame episodes."""
    out = tmp_path_factory.mktemp("walk")
    cfg, raw = load_experiment(ROOT / "configs" / "modular2d" / "lsystem_standard.yaml",
                               {"task.t_max": 1200, "task.reeval_t_max": 50,
                                "learner.population": 3, "budget.steps": 1000})
    run_experiment(cfg, raw, out / "standard", labels={"stopper": "standard"}, progress=False)
    return out


def _frames(gif: Path) -> int:
    with Image.open(gif) as im:
        return int(im.n_frames)


def test_the_report_shows_the_whole_episode_sped_up_and_says_so(short_run, tmp_path):
    md = write_report([short_run], tmp_path / "whole", html=False).read_text()
    assert ("standard (the whole 1,200-frame walk at 2x): "
            "![best of standard](best_all_runs__standard.gif)") in md
    assert _frames(tmp_path / "whole" / "best_all_runs__standard.gif") == 301  # 0, 4, ..., 1200
    md = write_report([short_run], tmp_path / "first", html=False, gif_frames=40).read_text()
    assert "standard (its first 40 of 1,200 frames at 1x): ![best of standard]" in md
    assert _frames(tmp_path / "first" / "best_all_runs__standard.gif") == 21  # 0, 2, ..., 40
