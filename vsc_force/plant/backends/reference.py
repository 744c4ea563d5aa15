"""The reference plant engine: numpy and Pinocchio, always available.

Each RK4 stage is ``pin.aba`` (WORLD), ``pin.computeMinverse`` and the k x k Baumgarte
system (D J Y) λ = Φ̈_free - Φ̈_target with Coulomb friction; docs/plant.md derives it.
"""

from __future__ import annotations

import itertools
import math

import numpy as np
import pinocchio as pin
from scipy.linalg.blas import dsymm, dsymv

from ...model.robot import _LWA
from ..contact_geometry import tangential_velocity
from ..contacts import ContactSet
from ..parameters import ContactDynamics, PlantWorld
from .base import (
    FAILURES,
    WORLD,
    PlantBackend,
    check_rank,
    diverged,
    failed,
    not_finite,
    residual_exceeded,
)


class _StageTerms:
    """What one RK4 stage knows about the contact point (mutable, short-lived)."""

    __slots__ = ("D", "J", "Minv", "a0", "acc", "kappa", "p", "pdot", "phi", "v", "w")


class ReferenceBackend(PlantBackend):
    """The numpy engine (the reference the others are tested against)."""

    name = "reference"
    path = "numpy"

    def __init__(self, world: PlantWorld):
        super().__init__(world)
        self._params = world.parameters
        self._kd, self._kp = world.parameters.kd, world.parameters.kp

    # ------------------------------------------------------------------ one stage
    def _terms(self, q, v, tau_eff, constrained: bool) -> _StageTerms:
        """q̈_free and, when constrained, M⁻¹, J, p, ṗ, p̈_free and the surface terms."""
        w = self.world
        model, data, fid = w.model, w.data, w.frame_id
        kin = _StageTerms()
        kin.a0 = pin.aba(model, data, q, v, tau_eff, WORLD)
        if not constrained:
            return kin
        # Upper triangle of M⁻¹, reusing the ABA pass; used through BLAS symv/symm.
        kin.Minv = pin.computeMinverse(model, data)
        J = pin.getFrameJacobian(model, data, fid, _LWA)[:3]  # data.J from the WORLD ABA
        kin.J = J
        pin.forwardKinematics(model, data, q, v, kin.a0)
        kin.p = pin.updateFramePlacement(model, data, fid).translation
        # Classical acceleration of the contact point at q̈_free: J q̈_free + J̇ v.
        kin.acc = pin.getFrameClassicalAcceleration(model, data, fid, _LWA).linear
        kin.v = v
        # ṗ = J v is only needed for friction and curvature (a frictionless plane: Φ̇ = A v).
        geometry = w.geometry
        kin.pdot = J @ v if self._params.friction or not geometry.all_planes else None
        kin.phi, kin.D, kin.w, kin.kappa = geometry.evaluate(kin.p, kin.pdot)
        return kin

    def _solve(self, kin: _StageTerms, idx: list[int]):
        """q̈ and λ (len(idx)) with the constraints ``idx`` imposed.

        Returns:
            (a, lam, signs, that): q̈ (nv), λ (k), the friction signs s (k, or None) and
            the regularized sliding direction t̂ (3, or None when μ = 0).
        """
        mu, v_reg = self._params.friction, self._params.sliding_regularization
        J, Minv = kin.J, kin.Minv
        if len(idx) == 1:
            i = idx[0]
            n = kin.D[i]
            A = n @ J
            phid = float(A @ kin.v)
            rhs = (float(n @ kin.acc) + kin.kappa[i]
                   + self._kd * phid + self._kp * kin.phi[i])
            if not mu:
                Y = dsymv(1.0, Minv, A)
                lam = rhs / float(A @ Y)
                return kin.a0 - lam * Y, np.array([lam]), None, None
            w = kin.w[i]
            vt = kin.pdot - (phid / (w * w)) * n
            that = vt / max(math.sqrt(float(vt @ vt)), v_reg)
            tJ = (mu * w) * (that @ J)
            Y = dsymv(1.0, Minv, A + tJ)
            lam = rhs / float(A @ Y)
            sign = 1.0
            if lam < 0.0:  # friction grows with |λ|: s = -1 if that is self-consistent
                Y_pull = dsymv(1.0, Minv, A - tJ)
                lam_pull = rhs / float(A @ Y_pull)
                if lam_pull <= 0.0:
                    Y, lam, sign = Y_pull, lam_pull, -1.0
            return kin.a0 - lam * Y, np.array([lam]), np.array([sign]), that
        full = len(idx) == self.world.m
        D = kin.D if full else kin.D[idx]
        phi = kin.phi if full else kin.phi[idx]
        kappa = kin.kappa if full else kin.kappa[idx]
        A = D @ J
        phid = A @ kin.v
        rhs = D @ kin.acc + kappa + self._kd * phid + self._kp * phi
        if not mu:
            Y = dsymm(1.0, Minv, A.T)
            lam = np.linalg.solve(A @ Y, rhs)
            return kin.a0 - Y @ lam, lam, None, None
        w = kin.w if full else kin.w[idx]
        vt = tangential_velocity(D, kin.pdot)
        that = vt / max(math.sqrt(float(vt @ vt)), v_reg)
        tJ = mu * (that @ J)
        signs = np.ones(len(idx))
        Y = dsymm(1.0, Minv, (A + np.outer(w, tJ)).T)
        lam = np.linalg.solve(A @ Y, rhs)
        if np.any(lam < 0.0):
            # Friction grows with |λ_i|: look for self-consistent signs s = sgn λ, first
            # the pattern the all-push solution suggests, then the others. If none is
            # (a Painlevé-type paradox, only with pulls and large μ), keep s = +1.
            first = tuple(np.where(lam < 0.0, -1.0, 1.0))
            patterns = [first] + [p for p in itertools.product((1.0, -1.0), repeat=len(idx))
                                  if p != first and any(x < 0 for x in p)]
            for pattern in patterns:
                s = np.array(pattern)
                Y_s = dsymm(1.0, Minv, (A + np.outer(w * s, tJ)).T)
                lam_s = np.linalg.solve(A @ Y_s, rhs)
                if np.all((lam_s < 0.0) == (s < 0.0)):
                    Y, lam, signs = Y_s, lam_s, s
                    break
        return kin.a0 - Y @ lam, lam, signs, that

    def _accel(self, q, v, tau_eff, idx) -> np.ndarray:
        """q̈ of one RK4 stage with the active set ``idx`` held fixed."""
        if not idx:
            return pin.aba(self.world.model, self.world.data, q, v, tau_eff, WORLD)
        return self._solve(self._terms(q, v, tau_eff, True), idx)[0]

    def _release(self, kin, idx):
        """Active-set loop: drop the most negative λ_i until every λ ≥ 0.

        Returns:
            (idx, (a, lam, signs, that), [(constraint, λ_i) released]).
        """
        idx, lifted = list(idx), []
        while idx:
            sol = self._solve(kin, idx)
            lam = sol[1]
            j = 0 if len(idx) == 1 else int(np.argmin(lam))
            if lam[j] >= 0.0:
                return idx, sol, lifted
            lifted.append((idx[j], float(lam[j])))
            del idx[j]
        return idx, (kin.a0, np.zeros(0), None, None), lifted

    # ------------------------------------------------------------------ dynamics
    def dynamics(self, t, q, v, tau, mask, resolve) -> ContactDynamics:
        """See :meth:`PlantBackend.dynamics`."""
        w = self.world
        idx = [int(i) for i in np.flatnonzero(mask)]
        kin = self._terms(q, v, w.tau_eff(t, tau), True)
        check_rank(q, kin.D, kin.J, kin.w, idx)
        if resolve:
            idx, (a, lam_k, signs, that), _ = self._release(kin, idx)
        elif idx:
            a, lam_k, signs, that = self._solve(kin, idx)
        else:
            a, lam_k, signs, that = kin.a0, np.zeros(0), None, None
        m = w.m
        lam = np.zeros(m)
        lam[idx] = lam_k
        F = np.zeros(3)
        if idx:
            F = kin.D[idx].T @ lam_k
            if that is not None:
                F = F + self._params.friction * that * float((kin.w[idx] * signs) @ lam_k)
        if kin.pdot is None:
            kin.pdot = kin.J @ v
        phi_dot = kin.D @ kin.pdot
        pddot = kin.acc + kin.J @ (a - kin.a0)
        phi_ddot = kin.D @ pddot + kin.kappa
        enforced = np.zeros(m, dtype=bool)
        enforced[idx] = True
        target = -self._kd * phi_dot - self._kp * kin.phi
        residual = np.where(enforced, phi_ddot - target, 0.0)
        out = ContactDynamics(a=a, lam=lam, F=F, f=None, phi=np.array(kin.phi),
                              phi_dot=phi_dot, phi_ddot=phi_ddot, active=enforced,
                              residual=residual)
        for name in ("a", "lam", "F", "phi_dot", "phi_ddot", "residual"):
            if not np.all(np.isfinite(getattr(out, name))):
                raise not_finite(t, name, getattr(out, name), q, v)
        return out

    # ------------------------------------------------------------------ integration
    def advance(self, t, q, v, tau, dt, substeps, contacts: ContactSet):
        """See :meth:`PlantBackend.advance`."""
        h = dt / substeps
        w, params = self.world, self._params
        # Overflow is caught by the divergence guard: no numpy warnings on the way.
        with np.errstate(over="ignore", invalid="ignore", divide="ignore"):
            for k in range(substeps):
                tk = t + k * h
                try:
                    q, v = self._substep(tk, q, v, tau, h, dt, substeps, contacts)
                except FAILURES as err:
                    raise failed(err, tk, q, v, dt, substeps) from err
            if contacts.idx:
                # The returned state is guarded too (substeps check their start states).
                pin.forwardKinematics(w.model, w.data, q)
                p = pin.updateFramePlacement(w.model, w.data, w.frame_id).translation
                phi = w.geometry.value(p)
                for i in contacts.idx:
                    if not abs(phi[i]) <= params.max_residual:
                        raise residual_exceeded(i, abs(phi[i]), params.max_residual, t + dt,
                                                q, v, dt, substeps)
        return q, v  # fresh arrays: every substep builds new ones

    def _substep(self, t, q, v, tau, h, dt, substeps, contacts: ContactSet):
        w, params = self.world, self._params
        idx = contacts.idx
        tau1 = w.tau_eff(t, tau)
        if idx:
            kin = self._terms(q, v, tau1, True)
            phi = kin.phi
            for i in idx:
                if not abs(phi[i]) <= params.max_residual:
                    raise residual_exceeded(i, abs(phi[i]), params.max_residual, t, q, v,
                                            dt, substeps)
            if params.unilateral:
                new_idx, sol, lifted = self._release(kin, idx)
                if lifted:
                    contacts.released(t, new_idx, lifted)
                    idx = contacts.idx
                a1 = sol[0]
            else:
                a1 = self._solve(kin, idx)[0]
        else:
            a1 = pin.aba(w.model, w.data, q, v, tau1, WORLD)
        h2 = 0.5 * h
        integrate, model = pin.integrate, w.model
        tau_mid = w.tau_eff(t + h2, tau)
        v2 = v + h2 * a1
        a2 = self._accel(integrate(model, q, h2 * v), v2, tau_mid, idx)
        v3 = v + h2 * a2
        a3 = self._accel(integrate(model, q, h2 * v2), v3, tau_mid, idx)
        v4 = v + h * a3
        a4 = self._accel(integrate(model, q, h * v3), v4, w.tau_eff(t + h, tau), idx)
        h6 = h / 6.0
        q_new = integrate(model, q, h6 * (v + 2.0 * (v2 + v3) + v4))
        v_new = v + h6 * (a1 + 2.0 * (a2 + a3) + a4)
        if not (math.isfinite(float(v_new @ v_new)) and math.isfinite(float(q_new @ q_new))):
            raise diverged("the state became non-finite", t, q, v, dt, substeps)
        if params.unilateral and len(idx) < w.m:
            q_new, v_new = contacts.touch_down(t + h, q_new, v_new)
        return q_new, v_new
