"""An affine start: [initial] deform (A(0)), velocity_gradient (A'(0)) or
[initial.rotate] (the rotating spheroid) applied to the [star]'s particles, and what a
run of such a scene says of itself: its I(t) against the ODE (analysis.affine) and its
density against the affine solution's (docs/physics.md, "Affine toy stars")."""

from dataclasses import dataclass

import numpy as np

from toystar.effects.base import constant_for_star
from toystar.errors import ConfigError
from toystar.physics.affine import JZ, apply_affine, bounded_gradient, invertible, spheroid_axis, spheroid_rate
from toystar.physics.polytrope import linear_gravity_constant


@dataclass
class AffineStart:
    """The affine map from the undeformed star's particles (as drawn, stretched or read)
    to the first state: x -> X + A0 (x - X), v -> v + Adot0 (x - X). The ODE's A(0) is
    stretch times A0 (the draw's stretch is a map too)."""

    A0: np.ndarray
    Adot0: np.ndarray
    stretch: float

    @property
    def ode_start(self):
        """(A(0), A'(0)) of the ODE, from the equilibrium: both times the stretch."""
        return self.stretch * self.A0, self.stretch * self.Adot0


def scene_lambda(scene):
    """lambda of the scene's linear gravity (its own, or the formula's for "auto"), or None."""
    values = scene.effects.get("linear_gravity")
    if values is None:
        return None
    if values["lambda"] != "auto":
        return values["lambda"]
    try:
        return constant_for_star("linear_gravity", "lambda", linear_gravity_constant, scene.star)
    except ConfigError as exc:
        raise ConfigError(f"{scene.source}: {exc}") from None


def affine_start(scene):
    """The scene's AffineStart, or None when it names no affine option."""
    initial = scene.initial
    rotate = initial.get("rotate")
    if rotate is None and initial.get("deform") is None and initial.get("velocity_gradient") is None:
        return None
    if rotate is not None:
        a = rotate["a"]
        c = spheroid_axis(a, scene.gamma) if rotate["c"] == "auto" else rotate["c"]
        A0 = np.diag([a, a, c])
        if rotate["omega"] == "auto":
            try:
                omega = spheroid_rate(a, c, scene_lambda(scene))
            except ValueError as exc:
                raise ConfigError(f"{scene.source}: [initial.rotate] omega = \"auto\": {exc}") from None
        else:
            omega = rotate["omega"]
        Adot0 = omega * JZ @ A0  # A = Rot_z(omega t) A0: A'(0) = omega Jz A0
        # the bounds [initial] deform and velocity_gradient are checked against, on the
        # matrices a and c (given or "auto") and omega make
        why = invertible(A0.tolist()) or bounded_gradient(Adot0)
        if why is not None:
            raise ConfigError(f"{scene.source}: [initial.rotate] a = {a:g}, c = {c:g}, omega = {omega:g}: its A(0) "
                              f"or A'(0) {why}")
    else:
        A0 = np.eye(3) if initial["deform"] is None else np.array(initial["deform"])
        Adot0 = np.zeros((3, 3)) if initial["velocity_gradient"] is None else np.array(initial["velocity_gradient"])
    return AffineStart(A0, Adot0, initial["stretch"])


def deform_particles(scene, x, v, m):
    """(x, v) of the [star]'s particles with the scene's affine map applied (the same
    arrays where it has none)."""
    start = affine_start(scene)
    if start is None:
        return x, v
    return apply_affine(x, v, m, start.A0, start.Adot0)


def affine_ode(scene):
    """(A(0), A'(0), lambda, gamma, nu) of the ODE a run of the scene follows, or None
    where it has none: no affine start, or not the toy star's forces (pressure and
    linear gravity, damping at most; a viscosity is no part of the ODE, its effect is
    the run's error)."""
    start = affine_start(scene)
    effects = scene.effects
    if start is None or "pressure" not in effects or "linear_gravity" not in effects or "self_gravity" in effects:
        return None
    A0, Adot0 = start.ode_start
    nu = effects["damping"]["nu"] if "damping" in effects else 0.0
    return A0, Adot0, scene_lambda(scene), scene.gamma, nu


def deformation_at(scene, t):
    """A(t) of the ODE the scene's star follows (3x3; for increasing times t, one a
    time), or None where the scene has no affine start or no ODE: what maps a snapshot's
    particles at time t back onto the undeformed star (the radial plots of a deformed
    star, redrawn from its files)."""
    ode = affine_ode(scene)
    if ode is None:
        return None
    from toystar.physics.affine import solve_affine

    A, _ = solve_affine(np.atleast_1d(np.asarray(t, dtype=np.float64)), *ode)
    return A[0] if np.ndim(t) == 0 else A


def affine_summary(scene, rows, state, profile):
    """The summary's entries of a run with an affine start, from its diagnostics rows:
    I(t)'s eigenvalue error against the ODE (max over the run), the principal axes' largest
    angle from the ODE's and the rotation's error; with a density and an equilibrium,
    the density error against the affine solution at the end (replacing the one against
    the undeformed profile) and A(t_end). {} for any other scene; for an affine scene
    without its ODE (another gravity), a note that its density error is against the
    undeformed profile."""
    from toystar.analysis.affine import compare_affine, deformed_density_error, moments_history

    if affine_start(scene) is None:
        return {}
    ode = affine_ode(scene)
    history = moments_history({k: np.array([row.get(k, np.nan) for row in rows]) for k in rows[0]})
    if ode is None or history is None or rows[0]["t"] != 0.0:
        why = ("the affine solution needs pressure and linear gravity" if ode is None else
               "its diagnostics have no second moments from t = 0")
        return {"affine_note": f"a deformed start without its ODE ({why}): the density error is against the "
                               f"undeformed profile, not meaningful"}
    t, I, L = history
    done = compare_affine(t, I, L, float(np.sum(state.m)), *ode)
    entries = {"affine_max_eigenvalue_error": done.max_eigenvalue_error,
               "affine_max_axis_angle_degrees": (float(np.degrees(np.nanmax(done.axis_angle)))
                                                 if np.any(np.isfinite(done.axis_angle)) else None),
               "affine_rotation_error": None if np.isnan(done.rotation_error) else done.rotation_error,
               "affine_A_end": done.A[-1].tolist()}
    if "density" in state.fields and profile is not None:
        r_max = 0.8 * profile.radius
        rms, mx = deformed_density_error(state.x, state.m, state.fields["density"], profile, done.A[-1], r_max)
        entries.update(density_rms_error=rms, density_max_error=mx, density_error_radius=r_max,
                       density_error_against="the affine solution rho0(|A^-1 x|)/det A at the end")
    return entries
