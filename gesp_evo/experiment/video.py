"""PNG snapshots and GIF/MP4 replays of a 2D creature: what ``gesp-evo replay`` writes.

They take plain data (a body spec and a terrain), simulate the body in ``Modular2DEnv`` and draw
every kept frame with ``gesp_evo.environments.modular2d.render.draw_frame``. Writing files sits
here, above the environments, so the renderer draws frames and nothing more (and imports no env).
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from numpy.typing import ArrayLike
from PIL import Image

from gesp_evo.environments.modular2d.body import BodySpec
from gesp_evo.environments.modular2d.builder import PhysicsParams
from gesp_evo.environments.modular2d.env import Modular2DEnv
from gesp_evo.environments.modular2d.render import draw_frame
from gesp_evo.environments.modular2d.terrain import Terrain

log = logging.getLogger(__name__)

#: the world's frames per simulated second (its time step's inverse)
WORLD_FPS = round(1.0 / PhysicsParams().dt)
#: a GIF's frames per second: at 25, every 2nd of the world's 50 frames plays in real time
GIF_FPS = 25
#: the most images past the first a walk's GIF holds: a longer walk keeps every k-th frame, so
#: a whole 4800-frame episode fits in the same 300 images (12 s at 25 frames/s, 8x real time)
GIF_IMAGES = 300


def walk_stride(frames: int, images: int = GIF_IMAGES, fps: int = GIF_FPS) -> int:
    """Every how many frames a GIF of ``frames`` simulated frames keeps one: real time at
    ``fps`` (50 / 25 = every 2nd), or fewer images when more than ``images`` would be needed."""
    real_time = max(1, round(WORLD_FPS / fps))
    return max(real_time, math.ceil(frames / images))


def speedup(every: int, fps: int = GIF_FPS) -> float:
    """How much faster than real time a GIF plays that keeps every ``every``-th frame at
    ``fps`` frames per second."""
    return every * fps / WORLD_FPS


def _make_env(body, terrain, mode: str, physics: PhysicsParams | None, size, t_max: int):
    return Modular2DEnv(
        body, terrain, mode=mode, t_max=t_max, physics=physics, render_mode="rgb_array",
        render_size=size,
    )


def render_rollout(
    body: BodySpec | dict | str | Path | None,
    terrain: str | Path | Terrain = "rough_seed4",
    *,
    frames: int = 1000,
    every: int = 2,
    size: tuple[int, int] = (640, 360),
    mode: str = "test",
    physics: PhysicsParams | None = None,
) -> list[np.ndarray]:
    """Simulate ``frames`` frames and return every ``every``-th frame as an RGB array (the
    first image is the spawn pose, the last the episode's end). Training mode stops early when
    the root leaves the ground at x < 0, as the training episode would."""
    return walk(body, terrain, frames=frames, every=every, size=size, mode=mode,
                physics=physics).images


@dataclass(frozen=True)
class Walk:
    """The drawn frames of a rollout: ``images[i]`` shows the body after ``t[i]`` frames, its
    root at ``x[i]``."""

    images: list[np.ndarray]
    t: list[int]
    x: list[float]


def walk(
    body: BodySpec | dict | str | Path | None,
    terrain: str | Path | Terrain = "rough_seed4",
    *,
    frames: int = 1000,
    every: int = 2,
    size: tuple[int, int] = (640, 360),
    mode: str = "test",
    physics: PhysicsParams | None = None,
) -> Walk:
    """``render_rollout`` with the frame and root x of each image: frame 0, every
    ``every``-th frame, and the last frame simulated (``frames``, or where the episode
    ended) whether or not it falls on the stride."""
    if frames < 0 or every < 1:
        raise ValueError("frames must be >= 0 and every >= 1")
    env = _make_env(body, terrain, mode, physics, size, max(frames, 1))
    env.reset()
    out = Walk([_labelled(env)], [0], [float(env.root_x)])
    for t in range(1, frames + 1):
        _obs, _r, terminated, _trunc, info = env.step(0)
        if t % every == 0 or terminated or t == frames:
            out.images.append(_labelled(env))
            out.t.append(t)
            out.x.append(float(env.root_x))
        if terminated:
            break
    env.close()
    return out


def _labelled(env) -> np.ndarray:
    label = f"t={env.frame}  x={env.root_x:.3f}"
    return draw_frame(env.built, env.terrain, env.render_size, label=label)


def save_replay(
    body: BodySpec | dict | str | Path | None,
    terrain: str | Path | Terrain,
    path: str | Path,
    *,
    frames: int = 1000,
    fps: int = GIF_FPS,
    every: int = 2,
    size: tuple[int, int] = (640, 360),
    mode: str = "test",
    physics: PhysicsParams | None = None,
) -> Path:
    """Write a GIF (``.gif``) or MP4 (``.mp4``, needs imageio-ffmpeg) of a body's rollout.

    The world runs at 50 frames/s; ``every=2`` with ``fps=25`` plays in real time. Returns the
    path written.
    """
    import imageio.v2 as imageio

    out = Path(path)
    suffix = out.suffix.lower()
    if suffix not in (".gif", ".mp4"):
        raise ValueError(f"replay path must end in .gif or .mp4, got {out.name!r}")
    images = render_rollout(
        body, terrain, frames=frames, every=every, size=size, mode=mode, physics=physics
    )
    frames_out: list[ArrayLike] = list(images)
    out.parent.mkdir(parents=True, exist_ok=True)
    if suffix == ".gif":
        write_gif(images, out, fps=fps)
    else:
        try:
            imageio.mimsave(out, frames_out, fps=fps, macro_block_size=1)
        except (ImportError, ValueError, RuntimeError) as exc:
            raise RuntimeError(
                f"writing MP4 needs the imageio-ffmpeg package ({exc}); use a .gif path instead"
            ) from exc
    log.info("wrote %d frames to %s", len(images), out)
    return out


def write_gif(images: list[np.ndarray], path: Path, *, fps: int = GIF_FPS) -> None:
    """Write RGB frames as a looping GIF with one palette for the whole animation.

    The palette is the median-cut of three frames (first, middle, last) side by side, and every
    frame is mapped onto it without dithering. The drawings use a few flat colours, so nothing
    visible is lost, and it is over 10x faster than quantizing each frame on its own (what
    ``imageio.mimsave`` does: ~7 s for a 300-frame report GIF), which dominated a small report.
    """
    if not images:
        raise ValueError("a GIF needs at least one frame")
    sample = [images[0], images[len(images) // 2], images[-1]]
    palette = Image.fromarray(np.concatenate(sample, axis=1)).quantize(
        colors=255, method=Image.Quantize.MEDIANCUT, dither=Image.Dither.NONE)
    frames = [Image.fromarray(a).quantize(palette=palette, dither=Image.Dither.NONE)
              for a in images]
    frames[0].save(path, save_all=True, append_images=frames[1:], duration=1000.0 / fps,
                   loop=0, optimize=False)


def save_snapshot(
    body: BodySpec | dict | str | Path | None,
    terrain: str | Path | Terrain,
    path: str | Path,
    *,
    frame: int = 0,
    size: tuple[int, int] = (640, 360),
    mode: str = "test",
    physics: PhysicsParams | None = None,
) -> Path:
    """Write a PNG of the body after ``frame`` frames (0: the spawn pose). Returns the path."""
    images = render_rollout(
        body, terrain, frames=frame, every=max(frame, 1), size=size, mode=mode, physics=physics
    )
    out = Path(path)
    out.parent.mkdir(parents=True, exist_ok=True)
    Image.fromarray(images[-1]).save(out)
    return out


def frame_count_for(seconds: float, dt: float = 1.0 / 50.0) -> int:
    """Frames of simulated time (helper for CLI options given in seconds)."""
    return int(math.ceil(seconds / dt))
