"""Checks of a scenario that cannot be right, before running (``vsc-force check``).

The paper's certificates (Eq. 20, 26, Theorem 2) take the uncertainty box as given; these
checks ask whether the box, the estimate and the start fit each other:

- :func:`surface_gap` — the estimated surfaces at the start are further from the true ones
  than any world of the box puts them (a typo in ``controller.surfaces``);
- :func:`box_misses_truth` — the scenario's own ``[plant]`` lies outside ``[uncertainty]``
  (the certificates then speak of worlds the plant is not in);
- :func:`start_outside_joint_limits` — ``initial`` is outside the URDF's joint range;
- :func:`gain_warnings` — K_p or Δ that a sampled loop cannot follow.

The first three are failures (exit 3), the last warnings.
"""

from __future__ import annotations

import numpy as np

from ..validation import shown
from .uncertainty import get_path, uncertain_parameters

GAP_SLACK = 1.5
"""The estimate may lie this many times the box's own spread from the truth."""
GAP_TOLERANCE = 0.005
"""... plus this distance [m] (a box with no surface parameter allows this much)."""
KP_TS_MAX = 1.0
"""K_p T_s above which the sampled e_p dynamics ė_p = -K_p e_p overshoot (Euler: ρ = K_p T_s,
monotone below 1, unstable above 2)."""
LAYER_ERROR_MAX = 1.0
"""Δ / K_p above which the boundary layer's guarantee |e_p| ≤ Δ/K_p is void [m or rad]."""


def _distance(surfaces, p: np.ndarray) -> np.ndarray:
    """Distance of p to each surface of a stack along its normal (Newton on φ = 0) [m]."""
    return np.array([float(np.linalg.norm(s.closest_point(p) - p)) for s in surfaces])


def surface_gap(experiment) -> str | None:
    """Why the estimated surfaces cannot be an estimate of the box's (or None).

    At the start contact point p0 (on the true surfaces), the distance d̂_i to estimated
    surface i is compared with the box's spread d_i = max over its worlds of the distance
    of p0 to that world's surface i; it fails when d̂_i > 1.5 d_i + 5 mm.
    """
    p0 = experiment.robot.frame_position(experiment.q0, experiment.coordinates.frame_id)
    d_hat = _distance(experiment.coordinates_hat.surfaces, p0)
    spread = np.zeros_like(d_hat)
    for world in experiment.worlds:
        spread = np.maximum(spread, _distance(world.coordinates.surfaces, p0))
    allowed = GAP_SLACK * spread + GAP_TOLERANCE
    bad = np.nonzero(d_hat > allowed)[0]
    if bad.size == 0:
        return None
    i = int(bad[0])
    est = experiment.scenario.data["controller"]["surfaces"][i]
    true = experiment.scenario.data["plant"]["surfaces"][i]
    return (f"controller.surfaces.{i} is {100 * d_hat[i]:.3g} cm from plant.surfaces.{i} at "
            f"the start point {shown(np.round(p0, 4))} m, but the uncertainty box puts the "
            f"true surface at most {100 * spread[i]:.3g} cm from it (allowed "
            f"{100 * allowed[i]:.3g} cm): estimated {_brief(est)}, true {_brief(true)}; fix "
            "the estimate or widen [uncertainty]")


def _brief(table) -> str:
    if not isinstance(table, dict):
        return repr(table)
    keys = [k for k in ("kind", "point", "center", "normal", "axis", "radius", "tilt", "shift")
            if k in table]
    return "{" + ", ".join(f"{k} = {table[k]!r}" for k in keys) + "}"


def box_misses_truth(experiment) -> list[str]:
    """The ``[uncertainty]`` intervals that do not contain the scenario's ``[plant]`` value."""
    data = experiment.scenario.data
    out = []
    for path, lo, hi in uncertain_parameters(data):
        try:
            value = get_path(data["plant"], path)
        except Exception:  # a default (a link mass from the URDF, a tilt of 0)
            value = 0.0 if path.rsplit(".", 1)[-1] in ("tilt", "shift", "tilt_axis") else None
        if value is None or isinstance(value, dict | str | bool):
            continue
        arr = np.atleast_1d(np.asarray(value, dtype=float))
        tol = 1e-9 * max(1.0, abs(lo), abs(hi))
        if np.any(arr < lo - tol) or np.any(arr > hi + tol):
            out.append(f"the true world lies outside its own uncertainty box: plant.{path} = "
                       f"{value!r} is not in uncertainty.{path} = [{lo:g}, {hi:g}]; the bounds "
                       "and certificates then speak of worlds the plant is not in; widen the "
                       "interval or fix the plant value")
    return out


def start_outside_joint_limits(experiment) -> str | None:
    """Which joint of the start configuration q0 is outside its URDF range (or None)."""
    jl = experiment.realism.joint_limits if experiment.realism is not None else None
    if jl is None or jl.mode == "ignore" or len(jl.names) == 0:
        return None
    x = experiment.q0[jl.iq]
    margin = 1e-9
    bad = np.nonzero((x < jl.lower - margin) | (x > jl.upper + margin))[0]
    if bad.size == 0:
        return None
    i = int(bad[0])
    more = f" (and {bad.size - 1} more joint(s))" if bad.size > 1 else ""
    return (f"initial: the start q0 (initial.q projected onto the true surfaces at "
            f"initial.position_error) has joint {jl.names[i]!r} at {x[i]:.4g}, outside its "
            f"URDF range [{jl.lower[i]:.4g}, {jl.upper[i]:.4g}]{more}; move initial.q or "
            "the trajectory's start inside the limits, or set plant.joint_limits = "
            "\"ignore\"")


def gain_warnings(experiment) -> list[str]:
    """K_p and Δ a sampled loop cannot follow (docs/scenarios.md, discrete-time estimate)."""
    ctrl = experiment.law or experiment.controller
    g = ctrl.gains
    Ts = experiment.scenario.sample_time
    out = []
    if g.Kp.size:
        kp = float(np.max(g.Kp))
        if kp * Ts > KP_TS_MAX:
            out.append(f"position gain controller.Kp = {kp:g} 1/s is too high for sample_time = "
                       f"{Ts:g} s: the sampled e_p loop has K_p T_s = {kp * Ts:.3g} (monotone "
                       f"below {KP_TS_MAX:g}, unstable above 2); use Kp <= {KP_TS_MAX / Ts:.3g}")
        layer = g.boundary_layer / float(np.min(g.Kp))
        if ctrl.kind == "vsc" and layer > LAYER_ERROR_MAX:
            out.append(f"boundary layer controller.boundary_layer = {g.boundary_layer:g} is so "
                       f"wide that its guarantee |e_p| <= Delta / K_p = {layer:.3g} says "
                       "nothing: inside it the switching term is a weak linear feedback; "
                       f"use boundary_layer <= {LAYER_ERROR_MAX * float(np.min(g.Kp)):.3g}")
    return out


def initial_force_warning(experiment) -> str | None:
    """A first reading that pulls (f0 < 0) where the contact is unilateral (or None)."""
    data = experiment.scenario.data
    f0 = np.asarray(experiment.f0, dtype=float)
    if not data["plant"]["unilateral"] or "force" not in data["initial"] or np.all(f0 >= 0):
        return None
    return (f"initial.force = {shown(np.round(f0, 4))} N reads a pull on a unilateral "
            "contact (a push reads positive): the first sample's law starts from a force "
            "the contact cannot give; give initial.force >= 0 or omit it (default f_d(0))")


def start_warnings(experiment) -> list[str]:
    """Every warning of this module."""
    out = gain_warnings(experiment)
    f0 = initial_force_warning(experiment)
    return out + ([f0] if f0 else [])


def start_failures(experiment) -> list[str]:
    """Every failure of this module (exit 3 of ``vsc-force check``)."""
    out = []
    gap = surface_gap(experiment)
    if gap:
        out.append(gap)
    out += box_misses_truth(experiment)
    joints = start_outside_joint_limits(experiment)
    if joints:
        out.append(joints)
    return out
