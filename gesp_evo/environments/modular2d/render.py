"""Headless drawing of the 2D world: RGB frames, PNG snapshots and GIF/MP4 replays.

Frames are drawn with PIL (no pygame, no display), so they work on servers and in CI. The camera
follows the root module. ``save_replay`` and ``save_snapshot`` are what ``gesp-evo replay``
calls: they take plain data (a body spec and a terrain) and simulate the body themselves.
"""

from __future__ import annotations

import logging
import math
from pathlib import Path

import numpy as np
from PIL import Image, ImageDraw

from gesp_evo.environments.modular2d.body import BodySpec
from gesp_evo.environments.modular2d.builder import BuiltBody, PhysicsParams
from gesp_evo.environments.modular2d.terrain import Terrain

log = logging.getLogger(__name__)

SKY = (235, 242, 250)
GROUND = (120, 100, 80)
GROUND_EDGE = (60, 50, 40)
RECT = (70, 130, 200)
CIRCLE = (220, 120, 60)
ROOT = (200, 60, 80)
OUTLINE = (20, 20, 30)
JOINT = (30, 30, 30)


def draw_frame(
    built: BuiltBody,
    terrain: Terrain,
    size: tuple[int, int] = (640, 360),
    *,
    scale: float = 40.0,
    center: tuple[float, float] | None = None,
    label: str | None = None,
) -> np.ndarray:
    """Draw the current state as an (height, width, 3) uint8 array.

    ``scale`` is pixels per metre; ``center`` the world point at the image centre (default:
    the root module, so the camera follows the creature).
    """
    w, h = size
    root = built.root
    cx, cy = center if center is not None else (root.position.x, root.position.y)

    def px(x: float, y: float) -> tuple[float, float]:
        return (w / 2 + (x - cx) * scale, h / 2 - (y - cy) * scale)

    img = Image.new("RGB", (w, h), SKY)
    d = ImageDraw.Draw(img)
    pts = terrain.points
    x_lo, x_hi = cx - w / (2 * scale) - 1, cx + w / (2 * scale) + 1
    keep = (pts[:, 0] >= x_lo) & (pts[:, 0] <= x_hi)
    idx = np.flatnonzero(keep)
    if idx.size:
        i0, i1 = max(idx[0] - 1, 0), min(idx[-1] + 1, len(pts) - 1)
        seg = [px(float(x), float(y)) for x, y in pts[i0 : i1 + 1]]
        bottom = h + 10
        d.polygon([(seg[0][0], bottom), *seg, (seg[-1][0], bottom)], fill=GROUND)
        d.line(seg, fill=GROUND_EDGE, width=2)
    modules = [built.spec.nodes[i].module for i in built.node_of_body]
    pairs = list(enumerate(zip(built.bodies, modules, strict=True)))
    for k, (body, m) in pairs[1:] + pairs[:1]:  # the root last, on top
        fill = ROOT if k == 0 else (RECT if m.kind == "rect" else CIRCLE)
        if m.kind == "rect":  # the corners in the order Chipmunk's box keeps them
            hw, hh = m.width / 2, m.height / 2
            corners = ((hw, -hh), (hw, hh), (-hw, hh), (-hw, -hh))
            d.polygon([px(*body.local_to_world(v)) for v in corners], fill=fill, outline=OUTLINE)
        else:
            r = m.radius * scale
            x, y = px(body.position.x, body.position.y)
            d.ellipse([x - r, y - r, x + r, y + r], fill=fill, outline=OUTLINE)
            ex, ey = px(*body.local_to_world((0.0, m.radius)))
            d.line([(x, y), (ex, ey)], fill=OUTLINE, width=1)
    for j in built.joints:
        x, y = px(*built.bodies[j.parent].local_to_world(j.anchor))
        d.ellipse([x - 2, y - 2, x + 2, y + 2], fill=JOINT)
    if label:
        d.text((8, 6), label, fill=OUTLINE)
    return np.asarray(img)


def _make_env(body, terrain, mode: str, physics: PhysicsParams | None, size, t_max: int):
    from gesp_evo.environments.modular2d.env import Modular2DEnv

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
    first image is the spawn pose). Training mode stops early when the root leaves the ground
    at x < 0, as the training episode would."""
    if frames < 0 or every < 1:
        raise ValueError("frames must be >= 0 and every >= 1")
    env = _make_env(body, terrain, mode, physics, size, max(frames, 1))
    env.reset()
    images = [_labelled(env)]
    for t in range(1, frames + 1):
        _obs, _r, terminated, _trunc, info = env.step(0)
        if t % every == 0 or terminated:
            images.append(_labelled(env))
        if terminated:
            break
    env.close()
    return images


def _labelled(env) -> np.ndarray:
    label = f"t={env.frame}  x={env.root_x:.3f}"
    return draw_frame(env.built, env.terrain, env.render_size, label=label)


def save_replay(
    body: BodySpec | dict | str | Path | None,
    terrain: str | Path | Terrain,
    path: str | Path,
    *,
    frames: int = 1000,
    fps: int = 25,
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
    out.parent.mkdir(parents=True, exist_ok=True)
    if suffix == ".gif":
        imageio.mimsave(out, images, duration=1000.0 / fps, loop=0)
    else:
        try:
            imageio.mimsave(out, images, fps=fps, macro_block_size=1)
        except (ImportError, ValueError, RuntimeError) as exc:
            raise RuntimeError(
                f"writing MP4 needs the imageio-ffmpeg package ({exc}); use a .gif path instead"
            ) from exc
    log.info("wrote %d frames to %s", len(images), out)
    return out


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
