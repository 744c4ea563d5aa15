"""The closed loop's compiled bookkeeping (kernels/loop_kernels.py, kernels/conditioning_kernels.py)
against plain Python and the numpy formulas they replace in the loop."""

from __future__ import annotations

import numpy as np
import pytest

from vsc_force.kernels import conditioning_kernels as ck
from vsc_force.kernels import loop_kernels as lk
from vsc_force.kernels.jit import jit_available
from vsc_force.model.forces import ForceSelection
from vsc_force.model.surfaces import Cylinder, Ellipsoid, Plane, Sphere, SurfaceStack

needs_numba = pytest.mark.skipif(not jit_available()[0], reason="numba unavailable")


@pytest.fixture(scope="module")
def compiled():
    assert lk.ensure_compiled()
    ck.ensure_compiled()


def _rotation(rng):
    Q, _ = np.linalg.qr(rng.normal(size=(3, 3)))
    return Q * np.sign(np.linalg.det(Q))


STACKS = {
    "plane": [Plane([0.1, 0.2, 0.3], [0.2, -1.0, 0.4])],
    "sphere": [Sphere([0.3, -0.1, 0.2], 0.4)],
    "cylinder": [Cylinder([0.0, 0.1, 0.0], [0.3, 0.2, 1.0], 0.25, side="inside")],
    "ellipsoid": [Ellipsoid([0.1, 0.0, 0.2], [0.3, 0.5, 0.2])],
    "groove": [Plane([0, 0, 0], [1.0, 0.0, 1.0]), Plane([0, 0, 0], [-1.0, 0.2, 1.0])],
}


@needs_numba
@pytest.mark.parametrize("name", sorted(STACKS))
@pytest.mark.parametrize("kind", ["normal", "direction"])
def test_reading_matches_the_numpy_formulas(compiled, name, kind):
    """p = R p_f + t, D̂ = SurfaceStack.jacobian, T = ForceSelection.matrix, f = T F."""
    rng = np.random.default_rng(len(name) + len(kind))
    stack = SurfaceStack(STACKS[name])
    m = len(stack)
    selection = (ForceSelection() if kind == "normal" else
                 ForceSelection.along(rng.normal(size=(m, 3))))
    pf = rng.normal(scale=0.1, size=3)
    reader = lk.Reading(stack.surfaces, selection, pf, ideal=True)
    for _ in range(20):
        R = np.asfortranarray(_rotation(rng))
        t = rng.normal(scale=0.3, size=3)
        F = rng.normal(scale=30.0, size=3)
        assert lk.reading(R, t, F, reader.work) == 0
        p = R @ pf + t
        D = stack.jacobian(p)
        T = selection.matrix(D)
        np.testing.assert_allclose(reader.p, p, rtol=0, atol=1e-15)
        np.testing.assert_allclose(reader.D, D, rtol=1e-14, atol=1e-14)
        np.testing.assert_allclose(reader.T, T, rtol=1e-14, atol=1e-15)
        np.testing.assert_allclose(reader.f, T @ F, rtol=1e-13, atol=1e-12)
        np.testing.assert_array_equal(reader.DT, np.concatenate([reader.D.ravel(),
                                                                 reader.T.ravel()]))
        assert np.shares_memory(reader.DT, reader.D) and np.shares_memory(reader.DT, reader.T)


@needs_numba
def test_reading_reports_a_point_where_the_estimate_is_not_differentiable(compiled):
    reader = lk.Reading([Sphere([0.0, 0.0, 0.0], 0.3)], ForceSelection(), np.zeros(3), True)
    R = np.asfortranarray(np.eye(3))
    assert lk.reading(R, np.zeros(3), np.zeros(3), reader.work) != 0  # at the centre


def test_a_surface_without_a_compiled_form_is_refused():
    class Custom(Plane):
        def value(self, p):  # redefines the math, not the record
            return 2.0 * super().value(p)

    with pytest.raises(ValueError):
        lk.Reading([Custom([0, 0, 0], [0, 0, 1])], ForceSelection(), np.zeros(3), True)


def _record_args(rng, nq=7, nv=7, m=2):
    layout = lk.RecordLayout((("q", nq), ("v", nv), ("tau", nv), ("f", m), ("p", 3),
                              ("F", 3), ("phi", m), ("lam", m), ("active", m),
                              ("DT", 6 * m), ("log", 4)))
    W = rng.normal(size=(3, 5))
    widx = np.array([1, 7, 14, 3], dtype=np.int64)
    arrays = {"q": rng.normal(size=nq), "v": rng.normal(size=nv), "tau": rng.normal(size=nv),
              "f": rng.normal(size=m), "p": rng.normal(size=3), "F": rng.normal(size=3),
              "phi": 1e-6 * rng.normal(size=m), "lam": rng.normal(size=m),
              "active": np.array([1, 0], dtype=np.int64), "DT": rng.normal(size=6 * m)}
    return layout, W, widx, arrays


@pytest.mark.parametrize("python", [False, True])
def test_record_writes_every_block_and_flags_an_insane_sample(python):
    if not python and not lk.ensure_compiled():
        pytest.skip("numba unavailable")
    record = getattr(lk.record, "py_func", lk.record) if python else lk.record
    rng = np.random.default_rng(3)
    layout, W, widx, a = _record_args(rng)
    R = np.full((4, layout.width), np.nan)
    p0 = a["p"] - 0.01
    lim = np.array([10.0 ** 2, 1e3 ** 2, 1e7 ** 2, *p0])
    order = ("q", "v", "tau", "f", "p", "F", "phi", "lam", "active", "DT")
    assert record(2, *(a[k] for k in order), W, widx, R, layout.cols, lim) == 0
    got = layout.arrays(R, 4)
    for k in order:
        np.testing.assert_array_equal(got[k][2], a[k])
    np.testing.assert_array_equal(got["log"][2], W.ravel()[widx])
    assert np.isnan(R[[0, 1, 3]]).all()
    for key, bad in (("v", 2e3), ("F", np.nan), ("p", 20.0), ("phi", 11.0)):
        b = dict(a)
        b[key] = a[key].copy()
        b[key][0] = bad
        assert record(1, *(b[k] for k in order), W, widx, R, layout.cols, lim) == lk.INSANE


@pytest.mark.parametrize("python", [False, True])
def test_within_is_the_joint_limit_test(python):
    if not python and not lk.ensure_compiled():
        pytest.skip("numba unavailable")
    within = getattr(lk.within, "py_func", lk.within) if python else lk.within
    iq = np.array([0, 2], dtype=np.int64)
    lo, hi = np.array([-1.0, -2.0]), np.array([1.0, 2.0])
    assert within(np.array([0.5, 9.0, -2.0]), iq, lo, hi)
    assert not within(np.array([1.5, 0.0, 0.0]), iq, lo, hi)
    assert not within(np.array([0.0, 0.0, np.nan]), iq, lo, hi)


@needs_numba
@pytest.mark.parametrize("hold,a,rng_on,ilim,cond", [
    (1, 0.0, True, True, True), (3, 0.6, True, False, True), (0, 0.3, False, True, False),
    (2, 0.0, True, True, False)])
def test_conditioning_kernels_compiled_equal_python(compiled, hold, a, rng_on, ilim, cond):
    """Readings with outliers, NaN and a filter; torques that saturate: bit for bit."""
    rng = np.random.default_rng(hold + int(10 * a))
    m, nv = 2, 3
    work = ck.new_work(m, nv, hold, a, (np.array([0.0, -5.0]), np.array([50.0, 5.0]))
                       if rng_on else None, np.array([0.02, 0.03]) if ilim else None, cond,
                       np.array([5.0, 5.0, 2.0]))
    w_c, w_p = work.copy(), work.copy()
    cond_p = ck.condition.py_func
    save_p, guard_p = ck.condition_saving.py_func, ck.guard.py_func
    integral_c, integral_p = np.zeros(m), np.zeros(m)
    for k in range(200):
        f = rng.normal(20.0, 30.0, size=m)
        if k % 17 == 0:
            f[k % m] = np.nan
        if k % 5 == 0:
            assert ck.condition(f, w_c) == cond_p(f, w_p) == 0
        else:
            assert ck.condition_saving(f, integral_c, w_c) == save_p(f, integral_p, w_p) == 0
        tau_c = rng.normal(0.0, 4.0, size=nv)
        tau_p = tau_c.copy()
        integral_c += rng.normal(0.0, 0.02, size=m)
        integral_p[:] = integral_c
        before = rng.normal(0.0, 0.01, size=m)
        assert ck.guard(tau_c, before, integral_c, w_c) == guard_p(tau_p, before, integral_p,
                                                                  w_p)
        np.testing.assert_array_equal(tau_c, tau_p)
        np.testing.assert_array_equal(integral_c, integral_p)
        np.testing.assert_array_equal(w_c, w_p)  # NaN in the same places too
    assert w_c[ck.C_SAMPLES] == 200 and w_c[ck.C_SAT] > 0
    assert (w_c[ck.C_CLAMPED] > 0) == rng_on
