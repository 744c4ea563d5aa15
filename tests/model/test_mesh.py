"""Mesh surfaces: a mesh file cast into a heightfield over a direction, and its refusals."""

from __future__ import annotations

import numpy as np
import pytest

from vsc_force import VscForceError
from vsc_force.exceptions import InvalidSurface
from vsc_force.model.surfaces import surface_from_spec

trimesh = pytest.importorskip("trimesh")


def wave(u, v):
    return 0.01 * np.sin(10 * u) * np.cos(8 * v)


def panel(n=61, lift=0.0):
    u = np.linspace(0.0, 0.3, n)
    U, V = np.meshgrid(u, u, indexing="ij")
    verts = np.column_stack([U.ravel(), V.ravel(), wave(U, V).ravel() + lift])
    i, j = np.meshgrid(np.arange(n - 1), np.arange(n - 1), indexing="ij")
    a = (i * n + j).ravel()
    faces = np.concatenate([np.column_stack([a, a + n, a + 1]),
                            np.column_stack([a + 1, a + n, a + n + 1])])
    return trimesh.Trimesh(verts, faces, process=False)


@pytest.mark.parametrize("suffix", [".stl", ".obj", ".ply"])
def test_a_panel_mesh_becomes_its_heightfield(tmp_path, suffix):
    path = tmp_path / f"panel{suffix}"
    panel().export(path)
    s = surface_from_spec({"kind": "mesh", "path": str(path), "resolution": 0.005})
    assert s.kind == "heightfield" and s.heights.shape == (60, 60)
    rng = np.random.default_rng(0)
    for u, v in rng.uniform(0.02, 0.28, (50, 2)):
        # the facets (5 mm) against the analytic wave: within the chord error Δ²κ/8
        assert abs(s.value([u, v, wave(u, v)])) < 2e-5
    assert s.value([0.1, 0.1, -0.05]) > 0  # material below


def test_millimetres_and_another_axis(tmp_path):
    m = panel()
    m.apply_scale(1000.0)
    m.apply_transform(trimesh.transformations.rotation_matrix(np.pi / 2, [1, 0, 0]))
    path = tmp_path / "mm.stl"
    m.export(path)  # the panel now stands on -y (its heights along -y)
    s = surface_from_spec({"kind": "mesh", "path": str(path), "resolution": 0.01,
                           "scale": 0.001, "axis": [0, -1, 0]})
    u, v = 0.13, 0.17
    assert abs(s.value([u, -wave(u, v), v])) < 5e-5


def test_not_a_height_function_missing_and_bad_files(tmp_path):
    stacked = trimesh.util.concatenate([panel(21), panel(21, lift=0.02)])
    stacked.export(tmp_path / "fold.stl")
    with pytest.raises(InvalidSurface, match="not a height function over the axis") as info:
        surface_from_spec({"kind": "mesh", "path": str(tmp_path / "fold.stl"),
                           "resolution": 0.02})
    assert isinstance(info.value, VscForceError) and "\n" not in str(info.value)
    trimesh.creation.icosphere(3, 0.1).export(tmp_path / "ball.stl")
    with pytest.raises(InvalidSurface, match="does not cover the grid node"):
        surface_from_spec({"kind": "mesh", "path": str(tmp_path / "ball.stl"),
                           "resolution": 0.01})
    ball = surface_from_spec({"kind": "mesh", "path": str(tmp_path / "ball.stl"),
                              "resolution": 0.01, "region": [-0.05, -0.05, 0.05, 0.05]})
    assert abs(ball.value([0.0, 0.0, 0.1])) < 2e-3  # the top of the (faceted) ball
    with pytest.raises(InvalidSurface, match=r"one of \['.stl', '.obj', '.ply'\]"):
        surface_from_spec({"kind": "mesh", "path": "part.step", "resolution": 0.01})
    with pytest.raises(InvalidSurface, match="no file"):
        surface_from_spec({"kind": "mesh", "path": str(tmp_path / "none.stl"),
                           "resolution": 0.01})
