"""Terrains: the paper's rough terrain rebuilt exactly, YAML validation, name resolution."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from gesp_evo.environments.modular2d.terrain import (
    Terrain,
    TerrainError,
    available_terrains,
    gym018_random_state,
    load_terrain,
    read_points_csv,
    rough_points,
    steps_points,
    terrain_from_config,
)

REPO = Path(__file__).resolve().parents[1]
#: The one copy of each shipped terrain, and of the original's terrain points (terrain_seed4.csv).
DATA = REPO / "gesp_evo" / "data" / "terrains"


def _reference() -> np.ndarray:
    return np.loadtxt(DATA / "terrain_seed4.csv", delimiter=",", skiprows=1)[:, 1:]


def test_rough_seed4_matches_reference_csv():
    pts = load_terrain("rough_seed4").points
    ref = _reference()
    assert pts.shape == ref.shape == (200, 2)
    np.testing.assert_allclose(pts, ref, rtol=0, atol=1e-9)


def test_rough_check_values_of_the_original():
    y = rough_points(4)[:, 1]
    assert np.all(y[:21] == 5.0)  # the start pad
    for i, v in {21: 5.043352, 22: 5.040668, 50: 4.212769, 100: 7.707331, 199: 15.468517}.items():
        assert y[i] == pytest.approx(v, abs=1e-6)
    assert rough_points(4)[-1, 0] == pytest.approx(92.8667, abs=1e-4)


def test_terrain_rng_is_private():
    before = np.random.get_state()[1].copy()  # noqa: NPY002 (checking global state)
    rough_points(4)
    gym018_random_state(7).uniform()
    assert np.array_equal(before, np.random.get_state()[1])  # noqa: NPY002


def test_points_terrain_equals_reference():
    np.testing.assert_array_equal(load_terrain("paper_points").points, _reference())


def test_shipped_terrains_exist_and_load():
    names = available_terrains()
    for name in ("flat", "rough_seed4", "steps", "paper_points"):
        assert name in names
        t = load_terrain(name)
        assert isinstance(t, Terrain) and t.points.shape[1] == 2


def test_steps_have_vertical_risers():
    pts = steps_points(height=5.0, pad=2.0, step_length=1.0, step_height=0.2, n_steps=3, tail=1.0)
    assert pts[0].tolist() == [0.0, 5.0] and pts[1].tolist() == [2.0, 5.0]
    assert pts[2].tolist() == [2.0, pytest.approx(5.2)]
    assert pts[-1, 1] == pytest.approx(5.6)
    assert load_terrain("steps").height_at(9.0) == 5.0


def test_load_by_path_and_mapping(tmp_path):
    f = tmp_path / "low.yaml"
    f.write_text("kind: flat\nheight: 1.0\nlength: 10\n")
    t = load_terrain(f)
    assert t.height_at(3.0) == 1.0 and t.x_range == (0.0, 10.0)
    t2 = load_terrain({"kind": "flat", "height": 1.0, "length": 10})
    assert t == t2


@pytest.mark.parametrize(
    ("text", "needle"),
    [
        ("kind: flat\nhieght: 3\n", "'hieght'"),
        ("kind: rough\nseed: -1\n", "'seed'"),
        ("kind: wavy\n", "'kind'"),
        ("height: 3\n", "'kind'"),
        ("kind: points\n", "'file'"),
        ("kind: points\nfile: missing.csv\n", "not found"),
        ("kind: flat\nfriction: -1\n", "'friction'"),
        ("- 1\n- 2\n", "mapping"),
        ("kind: [unclosed\n", "YAML"),
    ],
)
def test_bad_terrain_files_name_field_and_file(tmp_path, text, needle):
    f = tmp_path / "bad.yaml"
    f.write_text(text)
    with pytest.raises(TerrainError) as info:
        load_terrain(f)
    assert needle in str(info.value)
    assert "bad.yaml" in str(info.value)


def test_bad_points(tmp_path):
    f = tmp_path / "p.csv"
    f.write_text("x,y\n0,5\n2,5\n1,5\n")
    with pytest.raises(TerrainError, match="non-decreasing"):
        read_points_csv(f)
    f.write_text("x,y\n0,5\nzero,5\n")
    with pytest.raises(TerrainError, match="line 3"):
        read_points_csv(f)
    with pytest.raises(TerrainError, match="n >= 2"):
        Terrain(np.array([[0.0, 1.0]]))


def test_unknown_name_lists_known():
    with pytest.raises(TerrainError, match="rough_seed4"):
        load_terrain("no_such_terrain")
    with pytest.raises(TerrainError):
        terrain_from_config({"kind": "flat", "length": 0})


def test_names_resolve_to_the_package_data(monkeypatch, tmp_path):
    import gesp_evo.environments.modular2d.terrain as terrain_mod

    monkeypatch.chdir(tmp_path)  # a working directory without the repository's files
    path = terrain_mod.resolve_terrain_path("paper_points")
    assert path.resolve() == (DATA / "paper_points.yaml").resolve()
    assert [d.resolve() for d in terrain_mod.terrain_dirs()] == [DATA.resolve()]
    assert not (REPO / "configs" / "terrains").exists(), "a second copy of the shipped terrains"
    np.testing.assert_array_equal(load_terrain(path).points, _reference())
