"""Surfaces: φ, ∇φ and ∇²φ against geometry and finite differences (hypothesis).

Sign convention: φ > 0 inside the material, ∇φ points into it.
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from support.cases import rel_err

from vsc_force import Cylinder, Plane, Sphere, SurfaceStack, VscForceError
from vsc_force.exceptions import InvalidSurface
from vsc_force.model.surfaces import surface_from_spec

H = 1e-6
coordinate = st.floats(-2.0, 2.0, allow_nan=False)
vector = st.tuples(coordinate, coordinate, coordinate).map(np.array)
nonzero_vector = vector.filter(lambda x: np.linalg.norm(x) > 0.1)
unit = nonzero_vector.map(lambda x: x / np.linalg.norm(x))
radius = st.floats(0.1, 2.0)
side = st.sampled_from(["outside", "inside"])
distance = st.floats(0.1, 3.0)  # from the centre / axis: away from the singularity


def fd_gradient(fn, p, h=H):
    return np.array([(fn(p + h * e) - fn(p - h * e)) / (2 * h) for e in np.eye(3)])


def fd_hessian(surface, p, h=H):
    return np.array([(surface.gradient(p + h * e) - surface.gradient(p - h * e)) / (2 * h)
                     for e in np.eye(3)]).T


def check_derivatives(surface, p):
    grad = surface.gradient(p)
    hess = surface.hessian(p)
    assert np.linalg.norm(grad - fd_gradient(surface.value, p)) <= 1e-7 * max(
        1.0, np.linalg.norm(grad))
    assert np.linalg.norm(hess - fd_hessian(surface, p)) <= 1e-6 * max(
        1.0, np.linalg.norm(hess))
    np.testing.assert_allclose(hess, hess.T, atol=1e-12)


def perpendicular(u, w):
    """A unit vector perpendicular to u, built from w (any vector not parallel to u)."""
    x = np.cross(u, w)
    if np.linalg.norm(x) < 1e-3:
        x = np.cross(u, [1.0, 0.0, 0.0] if abs(u[0]) < 0.9 else [0.0, 1.0, 0.0])
    return x / np.linalg.norm(x)


# ---------------------------------------------------------------------------- plane
@settings(max_examples=60, deadline=None)
@given(point=vector, normal=nonzero_vector, p=vector)
def test_plane_derivatives_match_fd(point, normal, p):
    check_derivatives(Plane(point=point, normal=normal), p)


@settings(max_examples=60, deadline=None)
@given(point=vector, normal=nonzero_vector, w=nonzero_vector, s=coordinate,
       t=coordinate)
def test_plane_value_is_signed_distance_times_normal_length(point, normal, w, s, t):
    n_hat = normal / np.linalg.norm(normal)
    along = perpendicular(n_hat, w)
    plane = Plane(point=point, normal=normal)
    p = point + t * along + s * n_hat
    assert plane.value(p) == pytest.approx(s * np.linalg.norm(normal), abs=1e-9)
    np.testing.assert_array_equal(plane.gradient(p), normal)


def test_plane_keeps_its_normal_length_for_the_ums2_wall():
    alpha = 0.3
    wall = Plane(point=[0, 0, 0], normal=[1.0, -alpha, 0.0])
    x, y = 0.5, 0.2
    assert wall.value([x, y, 0.0]) == pytest.approx(x - alpha * y, abs=1e-15)
    np.testing.assert_array_equal(wall.gradient([x, y, 0.0]), [1.0, -alpha, 0.0])


# ---------------------------------------------------------------------------- sphere
@settings(max_examples=60, deadline=None)
@given(center=vector, R=radius, side=side, u=unit, rho=distance)
def test_sphere_derivatives_match_fd(center, R, side, u, rho):
    check_derivatives(Sphere(center=center, radius=R, side=side), center + rho * u)


@settings(max_examples=60, deadline=None)
@given(center=vector, R=radius, side=side, u=unit, rho=distance)
def test_sphere_value_and_normal(center, R, side, u, rho):
    sphere = Sphere(center=center, radius=R, side=side)
    p = center + rho * u
    sign = 1.0 if side == "outside" else -1.0
    assert sphere.value(p) == pytest.approx(sign * (R - rho), abs=1e-12)
    # The gradient is the unit normal pointing into the material.
    np.testing.assert_allclose(sphere.gradient(p), -sign * u, atol=1e-12)


def test_sphere_sides_put_the_material_where_they_say():
    ball = Sphere(center=[0, 0, 0], radius=1.0)
    bowl = Sphere(center=[0, 0, 0], radius=1.0, side="inside")
    inner, outer = np.array([0.5, 0, 0]), np.array([1.5, 0, 0])
    assert ball.value(inner) > 0 > ball.value(outer)   # solid ball: material inside
    assert bowl.value(outer) > 0 > bowl.value(inner)   # shell: material outside
    on = np.array([0.0, 1.0, 0.0])
    assert ball.value(on + 1e-3 * ball.gradient(on)) > 0
    assert bowl.value(on + 1e-3 * bowl.gradient(on)) > 0


# ---------------------------------------------------------------------------- cylinder
@settings(max_examples=60, deadline=None)
@given(point=vector, axis=nonzero_vector, R=radius, side=side, w=nonzero_vector,
       s=coordinate, rho=distance)
def test_cylinder_derivatives_match_fd(point, axis, R, side, w, s, rho):
    cylinder = Cylinder(point=point, axis=axis, radius=R, side=side)
    a = axis / np.linalg.norm(axis)
    check_derivatives(cylinder, point + s * a + rho * perpendicular(a, w))


@settings(max_examples=60, deadline=None)
@given(point=vector, axis=nonzero_vector, R=radius, side=side, w=nonzero_vector,
       s=coordinate, rho=distance)
def test_cylinder_value_and_normal(point, axis, R, side, w, s, rho):
    cylinder = Cylinder(point=point, axis=axis, radius=R, side=side)
    a = axis / np.linalg.norm(axis)
    u = perpendicular(a, w)
    p = point + s * a + rho * u
    sign = 1.0 if side == "outside" else -1.0
    assert cylinder.value(p) == pytest.approx(sign * (R - rho), abs=1e-12)
    np.testing.assert_allclose(cylinder.gradient(p), -sign * u, atol=1e-12)
    # Moving along the axis changes nothing.
    assert cylinder.value(p + 0.7 * a) == pytest.approx(cylinder.value(p), abs=1e-12)


def test_singular_points_are_refused():
    with pytest.raises(InvalidSurface, match=r"centre"):
        Sphere(center=[1, 2, 3], radius=1.0).gradient(np.array([1.0, 2.0, 3.0]))
    with pytest.raises(InvalidSurface, match=r"axis"):
        Cylinder(point=[0, 0, 0], axis=[0, 0, 1], radius=1.0).value(np.array([0, 0, 5.0]))


# ---------------------------------------------------------------------------- stacks
@settings(max_examples=40, deadline=None)
@given(center=vector, R=radius, side=side, u=unit, rho=distance, pdot=vector,
       normal=nonzero_vector)
def test_stack_time_derivative_of_D_matches_fd(center, R, side, u, rho, pdot, normal):
    stack = SurfaceStack([Sphere(center=center, radius=R, side=side),
                          Plane(point=center, normal=normal),
                          Cylinder(point=center, axis=normal, radius=R, side=side)])
    p = center + rho * u
    if np.linalg.norm(np.cross(u, normal)) * rho < 0.1:
        p = p + 0.5 * perpendicular(normal / np.linalg.norm(normal), u)  # off the axis
    phi, D, dD = stack.evaluate(p, pdot)
    np.testing.assert_allclose(phi, stack.value(p))
    np.testing.assert_allclose(D, stack.jacobian(p))
    fd = (stack.jacobian(p + H * pdot) - stack.jacobian(p - H * pdot)) / (2 * H)
    assert np.linalg.norm(dD - fd) <= 1e-6 * max(1.0, np.linalg.norm(dD))
    assert stack.hessians(p).shape == (3, 3, 3)


def test_tangent_basis_and_tangential_velocity():
    stack = SurfaceStack([Plane(point=[0, 0, 0], normal=[1.0, -0.3, 0.0]),
                          Sphere(center=[0, 0, -2.0], radius=2.0)])
    p = np.zeros(3)
    basis = stack.tangent_basis(p)
    assert basis.shape == (3, 1)
    np.testing.assert_allclose(basis.T @ basis, np.eye(1), atol=1e-12)
    np.testing.assert_allclose(stack.jacobian(p) @ basis, np.zeros((2, 1)), atol=1e-12)
    velocity = np.array([0.3, 1.0, 2.0])
    tangential = stack.tangential(p, velocity)
    np.testing.assert_allclose(stack.jacobian(p) @ tangential, [0, 0], atol=1e-12)
    np.testing.assert_allclose(tangential, basis @ (basis.T @ velocity), atol=1e-12)


def test_parallel_surfaces_are_refused():
    stack = SurfaceStack([Plane(point=[0, 0, 0], normal=[0, 0, 1]),
                          Plane(point=[0, 0, 1], normal=[0, 0, -2])])
    with pytest.raises(InvalidSurface, match=r"dependent"):
        stack.tangent_basis(np.zeros(3))
    with pytest.raises(InvalidSurface, match=r"surfaces 0 \(plane\) and 1 \(plane\)"):
        stack.check_independent(np.zeros(3))
    SurfaceStack([Plane(point=[0, 0, 0], normal=[0, 0, 1]),
                  Plane(point=[0, 0, 0], normal=[0, 1, 0])]).check_independent(np.zeros(3))


def test_stack_size_is_between_one_and_three():
    plane = Plane(point=[0, 0, 0], normal=[0, 0, 1])
    with pytest.raises(InvalidSurface, match=r"got 0"):
        SurfaceStack([])
    with pytest.raises(InvalidSurface, match=r"got 4"):
        SurfaceStack([plane] * 4)
    with pytest.raises(InvalidSurface, match=r"not a surface"):
        SurfaceStack(["plane"])


@pytest.mark.parametrize("surface", [
    Plane(point=[0.1, 0.2, 0.3], normal=[1.0, -0.3, 0.0]),
    Sphere(center=[0.0, 0.0, -1.0], radius=0.5, side="inside"),
    Cylinder(point=[0.0, 1.0, 0.0], axis=[0.0, 0.0, 3.0], radius=0.25),
])
def test_spec_round_trip_and_closest_point(surface):
    again = surface_from_spec(surface.spec())
    p = np.array([0.7, -0.4, 0.9])
    assert type(again) is type(surface)
    assert again.value(p) == pytest.approx(surface.value(p), abs=1e-15)
    assert abs(surface.value(surface.closest_point(p))) < 1e-12


# ---------------------------------------------------------------------------- bad input
def test_zero_plane_normal_is_refused():
    with pytest.raises(InvalidSurface) as err:
        Plane(point=[0, 0, 0], normal=[0.0, 0.0, 0.0])
    assert isinstance(err.value, VscForceError)
    assert "normal" in str(err.value) and "[0.0, 0.0, 0.0]" in str(err.value)


@pytest.mark.parametrize("R", [0.0, -0.5])
@pytest.mark.parametrize("make", [
    lambda R: Sphere(center=[0, 0, 0], radius=R),
    lambda R: Cylinder(point=[0, 0, 0], axis=[0, 0, 1], radius=R),
], ids=["sphere", "cylinder"])
def test_non_positive_radius_is_refused(make, R):
    with pytest.raises(InvalidSurface) as err:
        make(R)
    assert isinstance(err.value, VscForceError)
    assert "radius" in str(err.value) and f"got {R:g}" in str(err.value)


def test_numpy_scalar_radius_is_accepted_and_bool_refused():
    # Radii computed with numpy (e.g. read from an array) are ordinary positive numbers.
    assert Sphere(center=[0, 0, 0], radius=np.int64(2)).radius == 2.0
    assert Cylinder(point=[0, 0, 0], axis=[0, 0, 1], radius=np.float32(0.5)).radius == 0.5
    with pytest.raises(InvalidSurface, match=r"radius"):
        Sphere(center=[0, 0, 0], radius=True)


def test_unknown_side_lists_the_sides():
    with pytest.raises(InvalidSurface, match=r"'above'") as err:
        Sphere(center=[0, 0, 0], radius=1.0, side="above")
    assert "'outside', 'inside'" in str(err.value)


def test_zero_cylinder_axis_is_refused():
    with pytest.raises(InvalidSurface, match=r"axis"):
        Cylinder(point=[0, 0, 0], axis=[0, 0, 0], radius=1.0)


def test_unknown_surface_kind_lists_the_kinds():
    with pytest.raises(InvalidSurface) as err:
        surface_from_spec({"kind": "cone", "point": [0, 0, 0]})
    assert isinstance(err.value, VscForceError)
    message = str(err.value)
    assert "'cone'" in message
    assert all(f"'{k}'" in message for k in ("plane", "sphere", "cylinder", "ellipsoid"))


def test_non_string_surface_kind_is_refused():
    with pytest.raises(InvalidSurface, match=r"\['plane'\]") as err:
        surface_from_spec({"kind": ["plane"]})
    for kind in ("cylinder", "ellipsoid", "heightfield", "implicit", "plane", "sphere"):
        assert f"'{kind}'" in str(err.value), kind
    with pytest.raises(InvalidSurface, match=r"table"):
        surface_from_spec("plane")


def test_surface_spec_keys_are_checked():
    with pytest.raises(InvalidSurface, match=r"unknown key 'radius'.*'point', 'normal'"):
        surface_from_spec({"kind": "plane", "point": [0, 0, 0], "normal": [0, 0, 1],
                           "radius": 1.0})
    with pytest.raises(InvalidSurface, match=r"missing key 'radius'"):
        surface_from_spec({"kind": "sphere", "center": [0, 0, 0]})


def test_rel_err_helper_detects_differences():
    # The helper every FD test relies on must not be vacuous.
    assert rel_err([1.0, 2.0], [1.0, 2.0]) == 0.0
    assert rel_err([1.0, 2.1], [1.0, 2.0]) > 1e-2
