"""Implicit surfaces: parsing without eval, symbolic derivatives, the program, the kernel."""

from __future__ import annotations

import numpy as np
import pytest
from test_surfaces import check_derivatives

from vsc_force import VscForceError
from vsc_force.exceptions import InvalidSurface
from vsc_force.kernels import layout
from vsc_force.kernels.jit import jit_available
from vsc_force.model.freeform import Implicit
from vsc_force.model.surfaces import Sphere, surface_from_spec

needs_numba = pytest.mark.skipif(not jit_available(), reason="numba not installed")
SADDLE = {"kind": "implicit",
          "expression": "z0 + (x - 0.5)**2/(2*R1) - y**2/(2*R2) + a*sin(20*x)*cos(15*y) - z",
          "parameters": {"z0": 0.2, "R1": 0.8, "R2": 1.2, "a": 0.003}, "center": [0.5, 0, 0.2]}
EXPRESSIONS = [
    SADDLE,
    {**SADDLE, "tilt": 4.0, "tilt_axis": [1, 1, 0], "shift": [0.01, -0.02, 0.003]},
    {"kind": "implicit", "expression": "0.3 - sqrt(x**2 + y**2 + (z - 0.1)**2)"},  # a ball
    {"kind": "implicit", "expression": "log(1 + exp(x)) * tanh(y) + atan(z) / cosh(x) "
                                       "- sinh(0.1*y) + tan(0.2*z) + e**(-x) * pi"},
]


def sample(rng, k=15):
    return [np.array([0.5, 0.0, 0.2]) + rng.normal(scale=0.05, size=3) for _ in range(k)]


@pytest.mark.parametrize("spec", EXPRESSIONS)
def test_derivatives_match_finite_differences(spec):
    s = surface_from_spec(spec)
    for p in sample(np.random.default_rng(1)):
        check_derivatives(s, p)


def test_closed_forms_the_ball_and_the_saddle():
    ball = surface_from_spec(EXPRESSIONS[2])
    exact = Sphere([0, 0, 0.1], 0.3)
    for p in sample(np.random.default_rng(2)):
        assert ball.value(p) == pytest.approx(exact.value(p), abs=1e-14)
        np.testing.assert_allclose(ball.gradient(p), exact.gradient(p), atol=1e-13)
        np.testing.assert_allclose(ball.hessian(p), exact.hessian(p), atol=1e-12)
    saddle = surface_from_spec({**SADDLE, "parameters": {**SADDLE["parameters"], "a": 0.0}})
    H = saddle.hessian([0.5, 0.0, 0.2])
    np.testing.assert_allclose(np.diag(H), [1 / 0.8, -1 / 1.2, 0.0], atol=1e-14)


def test_motion_keys_move_the_zero_set_rigidly():
    s = surface_from_spec(SADDLE)
    moved = surface_from_spec(EXPRESSIONS[1])
    from vsc_force.model.surfaces import rotation_about

    R, c = rotation_about([1, 1, 0], 4.0), np.array([0.5, 0, 0.2])
    d = np.array([0.01, -0.02, 0.003])
    for p in sample(np.random.default_rng(3)):
        q = c + R @ (p - c) + d  # p's image under the motion
        assert moved.value(q) == pytest.approx(s.value(p), abs=1e-14)
    again = surface_from_spec(moved.spec())
    p = np.array([0.51, 0.02, 0.19])
    assert again.value(p) == pytest.approx(moved.value(p), abs=1e-15)


@pytest.mark.parametrize("expression, needle", [
    ("x +* y", "syntax error at column"),
    ("x + w", r"unknown symbol 'w'.*\['x', 'y', 'z'"),
    ("foo(x)", "unknown function 'foo'"),
    ("__import__('os').system('true')", "not allowed|unknown function"),
    ("x.real", "not allowed"),
    ("[x, y]", "not allowed"),
    ("abs(x) - z", "unknown function 'abs'"),
    ("1.0 + 2", "does not depend on x, y or z"),
    ("", "non-empty string"),
])
def test_bad_expressions_are_refused_in_one_line_naming_the_key(expression, needle):
    with pytest.raises(InvalidSurface, match=needle) as info:
        surface_from_spec({"kind": "implicit", "expression": expression})
    assert isinstance(info.value, VscForceError) and "\n" not in str(info.value)
    assert str(info.value).startswith("implicit:")


def test_no_eval_anywhere_in_the_module():
    import inspect

    from vsc_force.model.freeform import implicit

    source = inspect.getsource(implicit)
    assert "eval(" not in source.replace('mode="eval"', "") and "exec(" not in source
    assert "sympify" not in source and "parse_expr" not in source and "lambdify" not in source


def test_the_program_agrees_with_sympy_evaluation():
    import sympy

    s = surface_from_spec(EXPRESSIONS[3])
    x, y, z = (sympy.Symbol(n, real=True) for n in "xyz")
    for p in sample(np.random.default_rng(4), 5):
        at = dict(zip((x, y, z), p, strict=True))
        assert s.value(p) == pytest.approx(float(s._expr.evalf(subs=at)), rel=1e-13)
        want = [float(sympy.diff(s._expr, v).evalf(subs=at)) for v in (x, y, z)]
        np.testing.assert_allclose(s.gradient(p), want, rtol=1e-12)


@needs_numba
@pytest.mark.parametrize("spec", EXPRESSIONS)
def test_compiled_primitive_matches_the_numpy_terms(spec):
    from vsc_force.kernels import primitives

    primitives.ensure_compiled()
    s = surface_from_spec(spec)
    assert isinstance(s, Implicit)
    block = layout.surface_block([layout.record_of(s)])
    rng = np.random.default_rng(5)
    for p in sample(rng):
        pdot = rng.normal(size=3)
        grad, hv = np.zeros(3), np.zeros(3)
        status, phi, w = primitives.surface_terms(layout.SURF_IMPLICIT, block, p, pdot,
                                                  grad, hv)
        want_phi, want_grad, want_hv = s.terms(p, pdot)
        assert status == layout.SURFACE_OK
        assert phi == pytest.approx(want_phi, rel=1e-13, abs=1e-15)
        np.testing.assert_allclose(grad, want_grad, rtol=1e-12, atol=1e-14)
        np.testing.assert_allclose(hv, want_hv, rtol=1e-11, atol=1e-13)
        assert w == pytest.approx(np.linalg.norm(want_grad), rel=1e-13)
