"""Headless drawing of the 2D world: one RGB frame of a built body on its terrain.

Frames are drawn with PIL (no pygame, no display), so they work on servers and in CI. The camera
follows the root module. ``Modular2DEnv.render`` calls ``draw_frame``; simulating a body to write
a PNG snapshot or a GIF/MP4 replay is one layer up (``gesp_evo.experiment.video``), so this module
never imports the env.
"""

from __future__ import annotations

import numpy as np
from PIL import Image, ImageDraw

from gesp_evo.environments.modular2d.builder import BuiltBody
from gesp_evo.environments.modular2d.terrain import Terrain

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
