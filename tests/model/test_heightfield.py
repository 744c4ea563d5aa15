"""Heightfields and the scan model: derivatives, closed forms, error order, tables, kernel."""

from __future__ import annotations

import numpy as np
import pytest
from test_surfaces import check_derivatives

from vsc_force import VscForceError
from vsc_force.exceptions import InvalidSurface
from vsc_force.kernels import layout
from vsc_force.kernels.jit import jit_available
from vsc_force.model.freeform import HeightField, bspline, scan_surface
from vsc_force.model.surfaces import Sphere, surface_from_spec

needs_numba = pytest.mark.skipif(not jit_available(), reason="numba not installed")
L = 0.3  # [m] the grids' side


def wave(u, v):
    """An analytic height [m] and its derivatives: h = A sin(a u) cos(b v)."""
    A, a, b = 0.01, 2 * np.pi / L, np.pi / L
    s, c, sv, cv = np.sin(a * u), np.cos(a * u), np.sin(b * v), np.cos(b * v)
    return (A * s * cv, A * np.array([a * c * cv, -b * s * sv]),
            A * np.array([[-a * a * s * cv, -a * b * c * sv], [-a * b * c * sv, -b * b * s * cv]]))


def grid(n, **keys):
    return HeightField.from_function(lambda u, v: wave(u, v)[0], [0.4, -0.1, 0.3],
                                     L / (n - 1), (n, n), **keys)


TILTED = dict(axis=[0.2, -0.3, 1.0], u_axis=[1.0, 0.5, 0.0])
SURFACES = [grid(31), grid(31, side="above"), grid(21, **TILTED)]


def points(surface, rng, k=20, margin=0.0):
    for _ in range(k):
        u, v = rng.uniform(margin, L - margin, 2)
        yield surface.point(u, v) + rng.normal(scale=0.01) * surface.frame[:, 2]


@pytest.mark.parametrize("surface", SURFACES)
def test_derivatives_match_finite_differences(surface):
    for p in points(surface, np.random.default_rng(1)):
        check_derivatives(surface, p)
        phi, _, hv = surface.terms(p, np.array([0.3, -0.1, 0.2]))
        assert phi == pytest.approx(surface.value(p), abs=1e-15)
        np.testing.assert_allclose(hv, surface.hessian(p) @ [0.3, -0.1, 0.2], atol=1e-12)


def test_sampled_wave_reproduces_phi_normal_curvature_at_order_4_3_2():
    """Interpolation errors of h, ∇h, ∇²h fall as Δ⁴, Δ³, Δ² (ratios 16, 8, 4 on Δ/2)."""
    rng = np.random.default_rng(2)
    uv = rng.uniform(0.02, L - 0.02, (300, 2))
    errors = []
    for n in (21, 41):
        s = grid(n)
        e = np.zeros(3)
        for u, v in uv:
            h, g, H = s.height(u, v)
            h0, g0, H0 = wave(u, v)
            e = np.maximum(e, [abs(h - h0), np.abs(g - g0).max(), np.abs(H - H0).max()])
        errors.append(e)
    ratio = errors[0] / errors[1]
    assert errors[1][0] < 2e-7 and errors[1][2] < 0.05  # [m], [1/m]: h and curvature
    assert ratio[0] > 12 and ratio[1] > 6 and ratio[2] > 3, ratio
    # φ, the unit normal and the normal curvature from the world-frame quantities
    s = grid(41, **TILTED)
    for u, v in uv[:30]:
        p = s.point(u, v)
        assert abs(s.value(p)) < 1e-15
        h0, g0, H0 = wave(u, v)
        n0 = s.frame @ np.array([g0[0], g0[1], -1.0])
        grad = s.gradient(p)
        assert np.linalg.norm(grad / np.linalg.norm(grad) - n0 / np.linalg.norm(n0)) < 1e-5
        t = s.frame[:, 0]  # curvature along e_u: tᵀ∇²φ t = h_uu
        assert t @ s.hessian(p) @ t == pytest.approx(H0[0, 0], abs=0.05)


def test_nodes_are_interpolated_and_the_edges_continue_smoothly():
    s = grid(11)
    for i, j in ((0, 0), (3, 7), (10, 10)):
        assert s.height(i * s.spacing[0], j * s.spacing[1])[0] == pytest.approx(
            s.heights[i, j], abs=1e-15)
    # beyond the grid the edge cell's cubic continues: C² across the edge at u = L
    a, b = s.height(L - 1e-9, 0.1), s.height(L + 1e-9, 0.1)
    for x, y in zip(a, b, strict=True):
        np.testing.assert_allclose(x, y, atol=1e-6)


def test_tables_files_and_round_trip(tmp_path):
    s = SURFACES[2]
    again = surface_from_spec(s.spec())
    p = s.point(0.1, 0.2) + 0.003 * s.frame[:, 2]
    assert again.value(p) == pytest.approx(s.value(p), abs=1e-15)
    np.save(tmp_path / "h.npy", s.heights)
    np.savetxt(tmp_path / "h.csv", s.heights, delimiter=",")
    for name in ("h.npy", "h.csv"):
        f = surface_from_spec({"kind": "heightfield", "heights": str(tmp_path / name),
                               "origin": s.origin.tolist(), "spacing": s.spacing.tolist(),
                               **{k: v for k, v in TILTED.items()}})
        assert f.value(p) == pytest.approx(s.value(p), abs=1e-12)
        assert f.spec()["heights"] == str(tmp_path / name)


def test_tilt_turns_about_the_grid_centre_and_shift_moves_along_the_axis():
    s = SURFACES[0]
    c = s.reference_point
    t = surface_from_spec({**s.spec(), "tilt": 3.0, "tilt_axis": [0, 1, 0]})
    assert abs(t.value(c)) < 1e-12
    assert np.degrees(np.arccos(t.frame[:, 2] @ s.frame[:, 2])) == pytest.approx(3.0)
    d = surface_from_spec({**s.spec(), "shift": 0.002})
    assert d.value(c + np.array([0, 0, 0.002])) == pytest.approx(0.0, abs=1e-12)


@pytest.mark.parametrize("spec, needle", [
    ({"heights": [[0.0, np.nan, 0, 0]] * 4}, r"heights: 4 entries are not finite.*\[0, 1\]"),
    ({"heights": [[0.0] * 3] * 3}, "at least 4 nodes"),
    ({"heights": "panel.txt"}, r"one of \['.npy', '.csv'\]"),
    ({"heights": "missing.npy"}, "no file"),
    ({"spacing": -0.01}, "spacing"),
    ({"side": "left"}, r"side must be one of \['below', 'above'\]"),
    ({"axis": [0, 0, 1], "u_axis": [0, 0, 2]}, "u_axis .* is along the axis"),
])
def test_bad_heightfield_tables_are_refused_in_one_line(spec, needle):
    base = {"kind": "heightfield", "heights": np.zeros((4, 4)).tolist(), "origin": [0, 0, 0],
            "spacing": 0.01}
    with pytest.raises(InvalidSurface, match=needle) as info:
        surface_from_spec({**base, **spec})
    assert isinstance(info.value, VscForceError) and "\n" not in str(info.value)


# ---------------------------------------------------------------------------- scan
def test_scan_without_errors_reproduces_the_truth_and_its_errors_are_those_asked():
    truth = grid(61)
    exact = scan_surface(truth.spec(), resolution=0.005)
    assert exact.heights.shape == (61, 61)
    np.testing.assert_allclose(exact.heights, truth.heights, atol=1e-15)
    noisy = scan_surface(truth, resolution=0.005, noise_std=3e-4, offset=5e-4, seed=3)
    d = noisy.heights - truth.heights
    assert np.mean(d) == pytest.approx(5e-4, abs=3 * 3e-4 / 61)
    assert np.std(d) == pytest.approx(3e-4, rel=0.05)
    fitted = surface_from_spec({"kind": "scan", "of": truth.spec(), "resolution": 0.005,
                                "noise_std": 3e-4, "seed": 3, "fit_spacing": 0.02})
    assert fitted.heights.shape == (16, 16)
    rng = np.random.default_rng(4)
    err = [abs(fitted.value(p) - truth.value(p)) for p in points(truth, rng, 200, 0.02)]
    assert np.sqrt(np.mean(np.square(err))) < 0.35 * 3e-4  # the fit averages the noise
    tilted = surface_from_spec({"kind": "scan", "of": truth.spec(), "resolution": 0.01,
                                "tilt": 0.5})
    assert np.degrees(np.arccos(tilted.frame[:, 2] @ truth.frame[:, 2])) == pytest.approx(0.5)


def test_scan_of_an_analytic_kind_and_of_what_is_not_a_height_function():
    ball = Sphere([0.0, 0.0, 0.0], 0.5)
    s = scan_surface(ball, 0.01, origin=[-0.1, -0.1, 0.4], size=[0.2, 0.2])
    for p in (s.point(0.05, 0.05), s.point(0.1, 0.17)):
        assert abs(ball.value(p)) < 1e-6
    assert s.side == "below" and s.value([0.0, 0.0, 0.45]) > 0  # inside the ball
    with pytest.raises(InvalidSurface, match="not a height function over that axis"):
        scan_surface(ball, 0.01, origin=[0.45, -0.1, 0.4], size=[0.2, 0.2])
    with pytest.raises(InvalidSurface, match="needs the keys 'origin'"):
        surface_from_spec({"kind": "scan", "of": ball.spec(), "resolution": 0.01})
    with pytest.raises(InvalidSurface, match="fit_spacing must be >="):
        scan_surface(grid(11), 0.01, fit_spacing=0.005)


# ---------------------------------------------------------------------------- kernel
def test_records_and_the_surface_block():
    recs = [layout.record_of(s) for s in SURFACES[:2]]
    block = layout.surface_block(recs)
    n = SURFACES[0]._C.size + 2
    assert block.size == 2 * layout.SURF_STRIDE + 2 * n
    assert block[layout.SURF_DATA] == 2 * layout.SURF_STRIDE
    assert block[layout.SURF_STRIDE + layout.SURF_DATA] == layout.SURF_STRIDE + n
    assert block[2 * layout.SURF_STRIDE:][:2].tolist() == [31.0, 31.0]


@needs_numba
@pytest.mark.parametrize("surface", SURFACES)
def test_compiled_primitive_matches_the_numpy_terms(surface):
    from vsc_force.kernels import primitives

    primitives.ensure_compiled()
    block = layout.surface_block([layout.record_of(surface)])
    rng = np.random.default_rng(6)
    for p in [*points(surface, rng), surface.origin - 0.05 * surface.frame[:, 0]]:
        pdot = rng.normal(size=3)
        grad, hv = np.zeros(3), np.zeros(3)
        status, phi, w = primitives.surface_terms(layout.SURF_HEIGHTFIELD, block, p, pdot,
                                                  grad, hv)
        want_phi, want_grad, want_hv = surface.terms(p, pdot)
        assert status == layout.SURFACE_OK
        assert phi == pytest.approx(want_phi, abs=1e-15)
        np.testing.assert_allclose(grad, want_grad, rtol=1e-13, atol=1e-15)
        np.testing.assert_allclose(hv, want_hv, rtol=1e-11, atol=1e-13)
        assert w == pytest.approx(np.linalg.norm(want_grad), rel=1e-14)


def test_fitted_nodes_recover_a_smooth_function():
    x = np.linspace(0.0, 3.0, 61)
    H = np.sin(x[:, None]) * np.cos(x[None, :])
    g = bspline.fitted_nodes(H, (16, 16))
    xc = np.linspace(0.0, 3.0, 16)
    assert np.abs(g - np.sin(xc[:, None]) * np.cos(xc[None, :])).max() < 1e-4
