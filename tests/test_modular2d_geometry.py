"""Attachment geometry (docs/modular2d.md), pruning, the ground's anti-tunnelling fill, rendering."""

from __future__ import annotations

import math

import numpy as np
import pytest
from PIL import Image

from gesp_evo.environments.modular2d.body import ModuleParams, single_module_body
from gesp_evo.environments.modular2d.builder import PhysicsParams
from gesp_evo.environments.modular2d.env import Modular2DEnv
from gesp_evo.environments.modular2d.geometry import Pose, attach, is_pruned, site_offset
from gesp_evo.environments.modular2d.random_bodies import random_body
from gesp_evo.experiment.video import save_replay, save_snapshot

BOX = ModuleParams("rect", width=0.2, height=0.8, angle=math.pi / 2)
BALL = ModuleParams("circle", radius=0.25, angle=math.pi / 2)


def test_rect_sites_are_mirrored_faces():
    # with alpha = pi/2, "left" is the +x face, "right" the -x face, "top" the +y face
    root = Pose(5.0, 7.0, 0.0)
    left = attach(root, BOX, "left", BOX)
    right = attach(root, BOX, "right", BOX)
    top = attach(root, BOX, "top", BOX)
    assert (left.site_x, left.site_y) == pytest.approx((5.1, 7.0))
    assert (right.site_x, right.site_y) == pytest.approx((4.9, 7.0))
    assert (top.site_x, top.site_y) == pytest.approx((5.0, 7.4))
    # the child's +y axis points away from the parent; its centre is e = h/2 beyond the site
    assert (left.child.x, left.child.y, left.child.theta) == pytest.approx((5.5, 7.0, -math.pi / 2))
    assert (right.child.x, right.child.y) == pytest.approx((4.5, 7.0))
    assert (top.child.x, top.child.y, top.child.theta) == pytest.approx((5.0, 7.8, 0.0))
    assert left.ref == -math.pi / 2 and right.ref == math.pi / 2 and top.ref == 0.0
    assert left.child_anchor == (0.0, -0.4)


def test_circle_sites_and_distances():
    phi, d, turn = site_offset(BALL, "left")
    assert (phi, d, turn) == pytest.approx((math.pi, 0.25, math.pi / 2))
    att = attach(Pose(0.0, 0.0, 0.0), BALL, "left", BALL)
    assert (att.site_x, att.site_y) == pytest.approx((-0.25, 0.0))
    assert (att.child.x, att.child.y) == pytest.approx((-0.5, 0.0))


def test_rect_site_distance_is_boundary_along_direction():
    slanted = ModuleParams("rect", width=1.0, height=0.5, angle=math.pi / 4)
    phi, d, _ = site_offset(slanted, "right")  # phi = 3 pi / 4
    assert phi == pytest.approx(3 * math.pi / 4)
    assert d == pytest.approx(min(0.25 / math.sin(phi), 0.5 / abs(math.cos(phi))))


def test_pruning_rule_uses_full_diagonal_and_constant_threshold():
    diag = math.sqrt(0.2**2 + 0.8**2)
    assert is_pruned(BOX, Pose(0, 5.0 + diag - 1e-9, 0))
    assert not is_pruned(BOX, Pose(0, 5.0 + diag + 1e-9, 0))
    assert is_pruned(BALL, Pose(0, 5.2, 0)) and not is_pruned(BALL, Pose(0, 5.3, 0))


def test_ground_fill_stops_tunnelling_at_high_speed():
    # a ball falling from 60 m moves ~0.7 m per step, more than its diameter: a zero-thickness
    # segment would let it through; the filled ground catches it and pushes it back up
    ball = ModuleParams("circle", radius=0.25, angle=math.pi / 2)
    env = Modular2DEnv(
        single_module_body(ball), "flat", mode="test", physics=PhysicsParams(spawn=(5.0, 65.0))
    )
    env.reset()
    for _ in range(400):
        env.step(0)
    assert env.built.root.position.y == pytest.approx(5.25 + 0.01 - 0.005, abs=0.01)


def test_snapshot_and_gif(tmp_path):
    body = random_body(np.random.default_rng(4), 5)
    png = save_snapshot(body, "flat", tmp_path / "snap.png", frame=20, size=(120, 80))
    with Image.open(png) as im:
        assert im.size == (120, 80)
    gif = save_replay(body, "rough_seed4", tmp_path / "r.gif", frames=20, every=5, size=(64, 48))
    with Image.open(gif) as im:
        assert im.n_frames == 5  # spawn pose + frames 5, 10, 15, 20
    with pytest.raises(ValueError, match="gif or .mp4"):
        save_replay(body, "flat", tmp_path / "r.avi", frames=2)


def test_collinear_ground_pieces_merge_without_moving_the_surface():
    from gesp_evo.environments.modular2d.ground import surface_pieces
    from gesp_evo.environments.modular2d.terrain import load_terrain

    pts = load_terrain("rough_seed4").points
    pieces = surface_pieces(pts)
    assert pieces[0] == (0.0, 5.0, float(pts[20, 0]), 5.0)  # the flat pad is one piece
    assert len(pieces) == len(pts) - 1 - 19
    ends = {(p[0], p[1]) for p in pieces} | {(p[2], p[3]) for p in pieces}
    assert ends <= {(float(x), float(y)) for x, y in pts}  # only original points are used


@pytest.mark.parametrize("name", ["rough_seed4", "steps", "flat"])
def test_ground_polygons_keep_every_surface_vertex_exactly(name):
    from gesp_evo.environments.modular2d.builder import make_space
    from gesp_evo.environments.modular2d.ground import add_ground, surface_pieces
    from gesp_evo.environments.modular2d.terrain import load_terrain

    terrain = load_terrain(name)
    params = PhysicsParams()
    space, _ = make_space(params)
    shapes = add_ground(space, terrain, params)
    verts = {(v.x, v.y) for s in shapes for v in s.get_vertices()}
    for x0, y0, x1, y1 in surface_pieces(terrain.points):
        assert (x0, y0) in verts and (x1, y1) in verts
    if name == "rough_seed4":
        assert len(shapes) < 110  # convex stretches share one polygon


def test_a_gif_keeps_every_frame_in_the_drawings_colours(tmp_path):
    """One palette for the whole GIF (experiment.video.write_gif): each frame read back is the
    drawn frame up to the palette's rounding, a few levels per channel on average."""
    from gesp_evo.experiment.video import render_rollout, write_gif

    body = random_body(np.random.default_rng(4), 5)
    drawn = render_rollout(body, "rough_seed4", frames=40, every=10, size=(96, 64))
    write_gif(drawn, tmp_path / "w.gif", fps=10)
    with Image.open(tmp_path / "w.gif") as im:
        assert im.n_frames == len(drawn)
        for k, frame in enumerate(drawn):
            im.seek(k)
            back = np.asarray(im.convert("RGB"), dtype=int)
            assert np.abs(back - frame.astype(int)).max() <= 24
            assert np.abs(back - frame.astype(int)).mean() <= 3
    with pytest.raises(ValueError, match="at least one frame"):
        write_gif([], tmp_path / "none.gif")
