"""The Ellipsoid surface: φ, ∇φ, ∇²φ against finite differences and geometry, its table,
and every surface kind's compiled primitive against its numpy terms.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from test_surfaces import check_derivatives

from vsc_force import Cylinder, Ellipsoid, Plane, Sphere, VscForceError
from vsc_force.exceptions import InvalidSurface
from vsc_force.kernels import layout
from vsc_force.kernels.jit import jit_available
from vsc_force.model.surfaces import surface_from_spec

needs_numba = pytest.mark.skipif(not jit_available()[0], reason="numba unavailable")
angles = st.tuples(*[st.floats(-3.0, 3.0)] * 3).map(np.array)
axes = st.tuples(*[st.floats(0.1, 1.5)] * 3).map(np.array)
point = st.tuples(*[st.floats(-2.0, 2.0)] * 3).map(np.array)
side = st.sampled_from(["outside", "inside"])


def on_surface(e: Ellipsoid, u: np.ndarray) -> np.ndarray:
    """The point c + R Λ u of the ellipsoid for a unit u."""
    return e.center + e.rotation @ (e.semi_axes * u / np.linalg.norm(u))


@settings(max_examples=60, deadline=None)
@given(center=point, a=axes, rpy=angles, side=side, p=point)
def test_derivatives_match_fd(center, a, rpy, side, p):
    e = Ellipsoid(center, a, pin.rpy.rpyToMatrix(rpy), side=side)
    check_derivatives(e, p)
    pdot = np.array([0.3, -1.2, 0.7])
    phi, grad, hv = e.terms(p, pdot)
    assert phi == pytest.approx(e.value(p))
    np.testing.assert_allclose(grad, e.gradient(p), atol=1e-14)
    np.testing.assert_allclose(hv, e.hessian(p) @ pdot, atol=1e-12)


@settings(max_examples=60, deadline=None)
@given(center=point, a=axes, rpy=angles, u=point.filter(lambda x: np.linalg.norm(x) > 0.1),
       s=st.floats(0.2, 3.0))
def test_zero_set_sign_and_normal(center, a, rpy, u, s):
    """φ = 0 on c + R Λ u (‖u‖ = 1), > 0 inside the solid, ∇φ ∥ the ellipsoid's normal."""
    e = Ellipsoid(center, a, pin.rpy.rpyToMatrix(rpy))
    x = on_surface(e, u)
    assert abs(e.value(x)) < 1e-12 * max(1.0, float(np.max(a)) ** 2)
    inner = e.center + s * (x - e.center)  # along the ray through x
    assert np.sign(e.value(inner)) == np.sign(1.0 - s) or abs(1.0 - s) < 1e-9
    # The normal of {c + R Λ u}: R Λ⁻¹ u, pointing out; ∇φ points in (into the material).
    n = e.rotation @ (u / np.linalg.norm(u) / a)
    g = e.gradient(x)
    assert g @ n < 0
    tol = 1e-9 * np.linalg.norm(g) * np.linalg.norm(n)
    np.testing.assert_allclose(np.cross(g, n), 0.0, atol=tol)
    inside = Ellipsoid(center, a, pin.rpy.rpyToMatrix(rpy), side="inside")
    assert inside.value(inner) == pytest.approx(-e.value(inner))


def test_equal_axes_is_the_sphere_at_the_surface():
    """Same zero set, same unit gradient there, and φ = R - ρ to first order."""
    c, R = np.array([0.1, -0.2, 0.3]), 0.4
    for side in ("outside", "inside"):
        e, s = Ellipsoid(c, [R, R, R], side=side), Sphere(c, R, side=side)
        for u in np.random.default_rng(1).normal(size=(10, 3)):
            x = c + R * u / np.linalg.norm(u)
            assert abs(e.value(x)) < 1e-15 and abs(s.value(x)) < 1e-15
            np.testing.assert_allclose(e.gradient(x), s.gradient(x), atol=1e-14)
            y = c + (R + 1e-4) * u / np.linalg.norm(u)
            assert e.value(y) == pytest.approx(s.value(y), rel=1e-3)


def test_table_rpy_tilt_and_shift():
    rpy_deg = [20.0, -35.0, 110.0]
    e = surface_from_spec({"kind": "ellipsoid", "center": [0.5, 0, 0.2],
                           "semi_axes": [0.3, 0.2, 0.1], "rpy": rpy_deg, "side": "inside"})
    np.testing.assert_allclose(e.rotation, pin.rpy.rpyToMatrix(np.radians(rpy_deg)))
    again = surface_from_spec(e.spec())
    for p in np.random.default_rng(2).normal(size=(5, 3)):
        assert again.value(p) == pytest.approx(e.value(p), abs=1e-14)
    moved = surface_from_spec({**e.spec(), "tilt": 30.0, "tilt_axis": [0, 1, 0],
                               "shift": [0.0, 0.1, 0.0]})
    Rt = pin.rpy.rpyToMatrix(0.0, np.radians(30.0), 0.0)
    for p in np.random.default_rng(3).normal(size=(5, 3)):
        # the moved surface at the moved point equals the original at the point
        q = e.center + Rt @ (p - e.center) + [0.0, 0.1, 0.0]
        assert moved.value(q) == pytest.approx(e.value(p), abs=1e-12)


@pytest.mark.parametrize(("spec", "needle"), [
    ({"semi_axes": [0.3, 0.0, 0.1]}, "semi_axes"),
    ({"semi_axes": [0.3, 0.2]}, "semi_axes"),
    ({"rotation": [[1, 0, 0], [0, 1, 0], [0, 0, -1]]}, "rotation matrix"),
    ({"rotation": [[1, 0], [0, 1]]}, "rotation"),
    ({"rotation": np.eye(3).tolist(), "rpy": [0, 0, 0]}, "not both"),
    ({"side": "above"}, "side"),
    ({"colour": "red"}, "unknown key 'colour'"),
])
def test_bad_tables_are_refused_in_one_line(spec, needle):
    table = {"kind": "ellipsoid", "center": [0, 0, 0], "semi_axes": [0.3, 0.2, 0.1], **spec}
    with pytest.raises(InvalidSurface) as err:
        surface_from_spec(table)
    assert isinstance(err.value, VscForceError) and needle in str(err.value)
    assert "\n" not in str(err.value)


# ---------------------------------------------------------------- kernel records
SURFACES = [
    Plane([0.1, 0.2, -0.3], [0.3, -1.5, 2.0]),
    Sphere([0.2, -0.1, 0.4], 0.7), Sphere([0.2, -0.1, 0.4], 0.7, side="inside"),
    Cylinder([0.0, 0.3, 0.1], [1.0, 2.0, -0.5], 0.4, side="inside"),
    Ellipsoid([0.3, 0.1, -0.2], [0.5, 0.3, 0.2], pin.rpy.rpyToMatrix(0.3, -0.8, 2.0)),
    Ellipsoid([0.3, 0.1, -0.2], [0.5, 0.3, 0.2], side="inside"),
]


class _Reshaped(Sphere):
    """A subclass that redefines φ: it must not inherit Sphere's compiled record."""

    def value(self, p):
        return 2.0 * super().value(p)


def test_records_fit_the_stride_and_subclasses_get_none():
    for s in SURFACES:
        record = layout.record_of(s)
        assert record is not None and len(record.floats) <= layout.SURF_STRIDE
    assert layout.record_of(_Reshaped([0, 0, 0], 1.0)) is None


@needs_numba
def test_compiled_primitive_matches_the_numpy_terms():
    from vsc_force.kernels import primitives

    primitives.ensure_compiled()
    rng = np.random.default_rng(5)
    for s in SURFACES:
        record = layout.record_of(s)
        rec = np.array(layout.padded(record.floats, layout.SURF_STRIDE))
        for _ in range(20):
            p, pdot = rng.normal(size=3), rng.normal(size=3)
            grad, hv = np.zeros(3), np.zeros(3)
            status, phi, w = primitives.surface_terms(record.code, rec, p, pdot, grad, hv)
            want_phi, want_grad, want_hv = s.terms(p, pdot)
            assert status == layout.SURFACE_OK
            assert phi == pytest.approx(want_phi, rel=1e-13, abs=1e-14)
            np.testing.assert_allclose(grad, want_grad, rtol=1e-13, atol=1e-14)
            np.testing.assert_allclose(hv, want_hv, rtol=1e-12, atol=1e-13)
            assert w == pytest.approx(np.linalg.norm(want_grad), rel=1e-14)
    for s, p, code in ((SURFACES[1], SURFACES[1].center, layout.SURFACE_AT_CENTRE),
                       (SURFACES[3], SURFACES[3].point, layout.SURFACE_ON_AXIS)):
        record = layout.record_of(s)
        rec = np.array(layout.padded(record.floats, layout.SURF_STRIDE))
        status, _, _ = primitives.surface_terms(record.code, rec, p, p, np.zeros(3),
                                                np.zeros(3))
        assert status == code
        with pytest.raises(InvalidSurface, match=layout.SURFACE_FAILURES[code][:10]):
            s.value(p)
