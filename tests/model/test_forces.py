"""Interaction matrix L (Eqs. 3, 44) and force selection T (Eqs. 4-5).

F = L λ is the force on the environment: normal part Dᵀ λ, Coulomb friction of magnitude
μ ‖f_n‖ along the contact point's sliding velocity (errata to Eqs. 1 and 44).
"""

from __future__ import annotations

import numpy as np
import pytest
from support.cases import ums2_state_on_wall

from vsc_force import ForceSelection, Plane, Sphere, SurfaceStack, VscForceError
from vsc_force.exceptions import InvalidInput
from vsc_force.model.forces import (
    DEFAULT_SLIDING_REGULARIZATION,
    interaction_matrix,
    sliding_direction,
)

ALPHAS = (-0.2, 0.0, 0.3)
MUS = (0.0, 0.2)
SIGNS = (-1.0, 1.0)


@pytest.mark.parametrize("alpha", ALPHAS)
@pytest.mark.parametrize("mu", MUS)
@pytest.mark.parametrize("sign", SIGNS)
def test_ums2_interaction_matrix_is_eq44(ums2, alpha, mu, sign):
    q, v = ums2_state_on_wall(alpha, y=0.2, y_dot=0.3 * sign)
    t = ums2.terms(q, v, "tool")
    D = SurfaceStack([Plane(point=[0, 0, 0], normal=[1.0, -alpha, 0.0])]).jacobian(t.p)
    L = interaction_matrix(D, t.J @ v, mu)
    expected = [[1.0 + alpha * mu * sign], [-alpha + mu * sign], [0.0]]
    np.testing.assert_allclose(L, expected, rtol=1e-12, atol=1e-12)
    # f = F_x = T L λ with T = [1, 0, 0]: T L = 1 + α μ sgn(ẏ) (Eq. 5).
    T = ForceSelection.along([1.0, 0.0, 0.0]).matrix(D)
    np.testing.assert_allclose(T @ L, [[1.0 + alpha * mu * sign]], rtol=1e-12)


def _random_contact(seed):
    rng = np.random.default_rng(seed)
    n = rng.normal(size=3) * rng.uniform(0.5, 2.0)
    pdot = rng.normal(size=3)
    return n[None, :], pdot


@pytest.mark.parametrize("seed", range(10))
def test_friction_is_coulomb_along_the_sliding_velocity(seed):
    D, pdot = _random_contact(seed)
    mu, lam = 0.35, np.array([2.5])
    n_hat = D[0] / np.linalg.norm(D[0])
    v_t = pdot - (pdot @ n_hat) * n_hat
    F = interaction_matrix(D, pdot, mu) @ lam
    normal_force = (F @ n_hat) * n_hat
    friction = F - normal_force
    np.testing.assert_allclose(normal_force, D[0] * lam[0], atol=1e-12)   # Dᵀ λ
    assert np.linalg.norm(friction) == pytest.approx(mu * np.linalg.norm(normal_force))
    np.testing.assert_allclose(friction / np.linalg.norm(friction),
                               v_t / np.linalg.norm(v_t), atol=1e-12)


def test_frictionless_contact_gives_D_transpose_exactly():
    D, pdot = _random_contact(11)
    np.testing.assert_array_equal(interaction_matrix(D, pdot, 0.0), D.T)


def test_friction_fades_linearly_below_the_regularization_speed():
    D = np.array([[0.0, 0.0, 2.0]])
    v_reg = DEFAULT_SLIDING_REGULARIZATION
    for fraction in (0.25, 0.5, 1.0, 4.0):
        pdot = np.array([fraction * v_reg, 0.0, 0.3])  # the normal part is ignored
        L = interaction_matrix(D, pdot, mu=0.2)
        expected_x = 0.2 * 2.0 * min(fraction, 1.0)
        np.testing.assert_allclose(L[:, 0], [expected_x, 0.0, 2.0], atol=1e-15)
    np.testing.assert_array_equal(interaction_matrix(D, np.zeros(3), 0.2), D.T)


def test_friction_magnitude_follows_the_normal_force_for_a_pull():
    D, pdot = np.array([[0.0, 0.0, 1.0]]), np.array([1.0, 0.0, 0.0])
    F = interaction_matrix(D, pdot, 0.5, signs=np.array([-1.0])) @ np.array([-2.0])
    np.testing.assert_allclose(F, [1.0, 0.0, -2.0], atol=1e-15)


def test_two_constraints_slide_along_their_common_tangent():
    stack = SurfaceStack([Plane(point=[0, 0, 0], normal=[0, 0, 1]),
                          Sphere(center=[0, -1, 0], radius=1.0)])
    p = np.zeros(3)
    D = stack.jacobian(p)
    pdot = np.array([0.4, 0.2, -0.1])
    t_hat = sliding_direction(D, pdot)
    np.testing.assert_allclose(D @ t_hat, [0, 0], atol=1e-15)
    np.testing.assert_allclose(t_hat, [1, 0, 0], atol=1e-15)
    L = interaction_matrix(D, pdot, 0.1)
    assert L.shape == (3, 2)
    lam = np.array([3.0, 1.0])
    friction = L @ lam - D.T @ lam
    # One Coulomb force per constraint, each μ times that constraint's normal force.
    np.testing.assert_allclose(friction, [0.1 * (3.0 + 1.0), 0.0, 0.0], atol=1e-15)


def test_negative_friction_and_non_positive_regularization_are_refused():
    D, pdot = np.array([[0.0, 0.0, 1.0]]), np.array([1.0, 0.0, 0.0])
    with pytest.raises(InvalidInput, match=r"mu.*-0.2"):
        interaction_matrix(D, pdot, -0.2)
    with pytest.raises(InvalidInput, match=r"v_reg.*0"):
        interaction_matrix(D, np.zeros(3), 0.2, v_reg=0.0)


def test_normal_selection_gives_unit_estimated_normals():
    D_hat = np.array([[3.0, 0.0, 4.0], [0.0, 2.0, 0.0]])
    T = ForceSelection().matrix(D_hat)
    np.testing.assert_allclose(T, [[0.6, 0.0, 0.8], [0.0, 1.0, 0.0]])
    stack = SurfaceStack([Plane(point=[0, 0, 0], normal=[0, 0, 5.0])])
    np.testing.assert_allclose(ForceSelection().matrix_at(stack, np.zeros(3)), [[0, 0, 1.0]])


def test_direction_selection_is_normalized_and_round_trips():
    selection = ForceSelection.along([2.0, 0.0, 0.0])
    np.testing.assert_allclose(selection.matrix(np.ones((1, 3))), [[1.0, 0.0, 0.0]])
    assert selection.spec() == {"kind": "direction", "direction": [1.0, 0.0, 0.0]}
    assert ForceSelection().spec() == {"kind": "normal"}


def test_force_selection_bad_input():
    with pytest.raises(InvalidInput) as err:
        ForceSelection(kind="tangent")
    assert isinstance(err.value, VscForceError)
    assert "'tangent'" in str(err.value) and "'direction', 'normal'" in str(err.value)
    with pytest.raises(InvalidInput, match=r"non-zero"):
        ForceSelection.along([0.0, 0.0, 0.0])
    with pytest.raises(InvalidInput, match=r"rows of 3"):
        ForceSelection.along([1.0, 0.0])
    with pytest.raises(InvalidInput, match=r"1 direction.*m = 2"):
        ForceSelection.along([1.0, 0.0, 0.0]).matrix(np.eye(3)[:2])


def test_normal_selection_refuses_directions():
    from vsc_force.exceptions import InvalidInput
    from vsc_force.model.forces import ForceSelection

    with pytest.raises(InvalidInput, match="takes no directions"):
        ForceSelection(kind="normal", directions=((1.0, 0.0, 0.0),))
