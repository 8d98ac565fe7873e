"""Affine toy stars (docs/physics.md, "Affine toy stars"): the ODE
A'' = lambda [(det A)^(1-gamma) A^-T - A] - nu A', its special cases, its invariants,
and a run's I(t) against it."""

import json
import subprocess
import sys
import zipfile
from math import pi, sqrt

import numpy as np
import pytest
from scenes import scene

from toystar.analysis.affine import compare_affine, moments_history, ode_moments
from toystar.analysis.diagnostics import density_error
from toystar.io.diagnostics_file import read_columns
from toystar.io.snapshots import load_snapshot
from toystar.physics.affine import (
    JZ,
    affine_acceleration,
    affine_angular_momentum,
    affine_energy,
    affine_potential,
    apply_affine,
    rotation_z,
    solve_affine,
    spheroid_axis,
    spheroid_rate,
)
from toystar.physics.breathing import breathing_radius
from toystar.physics.polytrope import analytic_density, linear_gravity_constant
from toystar.simulation.driver import run_scene
from toystar.simulation.run_folder import snapshot_deformation
from toystar.simulation.scene import builtin_scenes, dump_toml, load_scene

LAM = 2.01203286081606  # Table 1
S = np.array([[1.0, 0.5, 0.0], [0.5, -0.5, 0.3], [0.0, 0.3, -0.5]])  # symmetric, traceless
W = np.array([[0.0, -1.0, 0.5], [1.0, 0.0, -0.3], [-0.5, 0.3, 0.0]])  # antisymmetric
S2 = np.array([[0.5, 0.2, -0.3], [0.2, 0.3, 0.4], [-0.3, 0.4, -0.8]])
TUMBLING = (np.eye(3) + 0.08 * S, 0.3 * W + 0.2 * S2)


def zero_crossings(t, y):
    """The times y crosses zero (linear interpolation between the samples)."""
    k = np.nonzero(np.sign(y[1:]) != np.sign(y[:-1]))[0]
    return t[k] - y[k] * (t[k + 1] - t[k]) / (y[k + 1] - y[k])


def test_the_force_is_minus_the_gradient_of_the_potential():
    """-dU/dA = lambda [(det A)^(1-gamma) A^-T - A], by central differences of U at a
    general A, for three gamma."""
    A = TUMBLING[0] + 0.05 * W
    for gamma in (5 / 3, 2.0, 3.0):
        grad = np.empty((3, 3))
        for i in range(3):
            for j in range(3):
                e = np.zeros((3, 3))
                e[i, j] = 1e-6
                grad[i, j] = (affine_potential(A + e, LAM, gamma) - affine_potential(A - e, LAM, gamma)) / 2e-6
        assert np.allclose(-grad, affine_acceleration(A, np.zeros((3, 3)), LAM, gamma), rtol=0, atol=1e-8)


def test_potential_times_the_star_size_is_its_internal_plus_potential_energy():
    """U(A) M <|xi|^2>/3 is the star's energy: at A = I the potential sum m lambda r^2/2
    plus the internal energy integral K rho^gamma/(gamma-1) dV of the analytic n = 1 profile
    (the virial theorem gives E_int = lambda M <r^2> / (3 (gamma-1)))."""
    r = np.linspace(0.0, 0.75, 200001)
    rho = analytic_density(r, 2.0, 0.75, 0.1, 1.0, LAM)
    shell = 4 * pi * r * r
    M = np.trapezoid(rho * shell, r)
    r2 = np.trapezoid(rho * r * r * shell, r) / M
    internal = np.trapezoid(0.1 * rho ** 2 / 1.0 * shell, r)  # K rho^gamma / (gamma - 1), gamma = 2
    potential = 0.5 * LAM * M * r2
    assert M == pytest.approx(2.0, rel=1e-8)
    assert affine_potential(np.eye(3), LAM, 2.0) * M * r2 / 3 == pytest.approx(internal + potential, rel=1e-8)


def test_isotropic_A_is_the_breathing_mode():
    """A = (R/R0) I: the ODE reduces to R'' = lambda R0 (R0/R)^(1+3/n) - lambda R
    (physics.breathing), for n = 1 and 1.5, with and without damping."""
    t = np.linspace(0.0, 8.0, 81)
    for n, nu in ((1.0, 0.0), (1.5, 0.3)):
        A, _ = solve_affine(t, 1.15 * np.eye(3), np.zeros((3, 3)), LAM, 1 + 1 / n, nu)
        x, _ = breathing_radius(t, 1.15, LAM, n, nu)
        assert np.max(np.abs(A[:, 0, 0] - x)) < 1e-9
        assert np.max(np.abs(A - A[:, :1, :1] * np.eye(3))) < 1e-12  # it stays isotropic


@pytest.mark.parametrize("gamma", [5 / 3, 2.0, 3.0])
def test_small_traceless_symmetric_perturbation_has_omega_squared_two_lambda(gamma):
    """A = I + eps S, S symmetric traceless: eps'' = -2 lambda eps whatever gamma is (the
    pressure term's first order is -eps S, as the gravity's): period 2 pi / sqrt(2 lambda)
    = 3.1322 for Table 1; the breathing period, 2 pi / sqrt(lambda (3 gamma - 1)), is
    not it."""
    eps = 1e-5
    t = np.linspace(0.0, 12.0, 12001)
    A, _ = solve_affine(t, np.eye(3) + eps * S, np.zeros((3, 3)), LAM, gamma)
    crossings = zero_crossings(t, A[:, 0, 0] - 1.0)
    period = 2.0 * np.mean(np.diff(crossings))
    assert 2 * pi / sqrt(2 * LAM) == pytest.approx(3.1322, abs=1e-4)
    assert period == pytest.approx(2 * pi / sqrt(2 * LAM), rel=1e-6)
    assert abs(period - 2 * pi / sqrt(LAM * (3 * gamma - 1))) > 0.1
    amplitude = (A[:, 0, 0] - 1.0) / S[0, 0]
    assert np.max(np.abs(A - np.eye(3) - amplitude[:, None, None] * S)) < 1e-3 * eps  # it keeps its shape S


def test_antisymmetric_perturbation_is_neutral():
    """A = I + eps W, W antisymmetric (a small rotation): no restoring force to first
    order, so it stays put (to O(eps^2)), and A'(0) = eps W drifts as I + eps W t,
    while the symmetric S oscillates with amplitude eps."""
    eps = 1e-4
    t = np.linspace(0.0, 10.0, 101)
    A, _ = solve_affine(t, np.eye(3) + eps * W, np.zeros((3, 3)), LAM, 2.0)
    assert np.max(np.abs(A - (np.eye(3) + eps * W))) < 0.01 * eps
    A, _ = solve_affine(t, np.eye(3), eps * W, LAM, 2.0)
    assert np.max(np.abs(A - np.eye(3) - eps * W * t[:, None, None])) < 0.01 * eps
    A, _ = solve_affine(t, np.eye(3) + eps * S, np.zeros((3, 3)), LAM, 2.0)
    assert np.max(np.abs(A - (np.eye(3) + eps * S))) > eps


@pytest.mark.parametrize("gamma", [5 / 3, 2.0])
def test_rotating_oblate_spheroid_is_steady(gamma):
    """A = Rot_z(Omega t) diag(a, a, c) with c = a^(-2(gamma-1)/(gamma+1)) and
    Omega^2 = lambda (1 - c^2/a^2) solves the ODE exactly (a = 1.2, gamma = 2: c = 0.8855,
    Omega = 0.9572); 1 % off the rate, it does not."""
    a = 1.2
    c = spheroid_axis(a, gamma)
    omega = spheroid_rate(a, c, LAM)
    if gamma == 2.0:
        assert (round(c, 4), round(omega, 4)) == (0.8855, 0.9572)
    D = np.diag([a, a, c])
    t = np.linspace(0.0, 10.0, 101)
    for rate, steady in ((omega, True), (1.01 * omega, False)):
        A, _ = solve_affine(t, D, rate * JZ @ D, LAM, gamma)
        exact = np.array([rotation_z(rate * s) @ D for s in t])
        deviation = np.max(np.abs(A - exact))
        assert (deviation < 1e-9) if steady else (deviation > 1e-3), (rate, deviation)


def test_energy_and_angular_momentum_are_conserved_to_the_integrators_order():
    """nu = 0, the tumbling start: classical RK4 keeps the energy tr(A'^T A')/2 + U(A)
    and the angular momentum A' A^T - A A'^T to an error that falls at least as step^4
    (its order; measured: as step^5, 32 times smaller per halving, 1.6e-9 and 4.8e-11 at
    steps 0.025 and 0.0125), below 1e-13 at the default step 2e-3 over t = 10."""
    t = np.linspace(0.0, 10.0, 201)
    drift = {}
    for step in (0.05, 0.025, 2e-3):  # (steps that land on the samples, 0.05 apart)
        A, V = solve_affine(t, *TUMBLING, LAM, 2.0, max_step=step)
        E = np.array([affine_energy(a, v, LAM, 2.0) for a, v in zip(A, V)])
        L = np.array([affine_angular_momentum(a, v) for a, v in zip(A, V)])
        drift[step] = (np.max(np.abs(E - E[0])) / E[0], np.max(np.abs(L - L[0])) / np.max(np.abs(L[0])))
    for k in range(2):
        order = np.log2(drift[0.05][k] / drift[0.025][k])
        assert 3.8 < order < 5.5, (k, order)
        assert drift[2e-3][k] < 1e-12
    assert np.max(np.abs(L[0])) > 0.1  # a real spin to keep


def test_damping_takes_energy_at_twice_nu_times_the_kinetic():
    """nu > 0: dE/dt = -nu tr(A'^T A') = -2 nu (kinetic), so E(t) + integral 2 nu K dt = E(0)."""
    nu = 0.3
    t = np.linspace(0.0, 10.0, 10001)
    A, V = solve_affine(t, *TUMBLING, LAM, 2.0, nu)
    E = np.array([affine_energy(a, v, LAM, 2.0) for a, v in zip(A, V)])
    K = 0.5 * np.sum(V * V, axis=(1, 2))
    lost = np.concatenate(([0.0], np.cumsum(0.5 * (K[1:] + K[:-1]) * np.diff(t)))) * 2 * nu
    rest = affine_potential(np.eye(3), LAM, 2.0)  # the equilibrium's, the least there is
    assert E[0] - E[-1] > 0.5 * (E[0] - rest)  # it does lose most of its energy of motion
    assert np.max(np.abs(E + lost - E[0])) < 1e-6 * E[0]


def test_affine_map_of_particles_gives_the_second_moment_A_I_A_transposed():
    """x -> X + A (x - X): I = A I_xi A^T about the centre of mass, which stays; the
    ODE's I(0) from a run's own I(0) is the run's (ode_moments)."""
    rng = np.random.default_rng(3)
    x, m = rng.normal(size=(500, 3)), rng.uniform(0.5, 1.5, 500)
    A, Adot = TUMBLING
    y, v = apply_affine(x, np.zeros_like(x), m, A, Adot)
    com = lambda p: (m[:, None] * p).sum(axis=0) / m.sum()  # noqa: E731
    moment = lambda p: np.einsum("i,ij,ik->jk", m, p - com(p), p - com(p)) / m.sum()  # noqa: E731
    assert np.allclose(com(y), com(x), atol=1e-14)
    assert np.allclose(moment(y), A @ moment(x) @ A.T, atol=1e-13)
    assert np.allclose(com(v), 0.0, atol=1e-14)
    _, I, _ = ode_moments(np.array([0.0]), moment(y), A, Adot, LAM, 2.0)
    assert np.allclose(I[0], moment(y), atol=1e-14)


def test_the_comparison_of_an_exact_affine_history_has_no_error():
    """I(t) and L(t) made from the ODE itself compare with zero error, a rotating
    spheroid's rotation angle included; the same history 1 % slower in time does not."""
    a = 1.2
    c = spheroid_axis(a, 2.0)
    omega = spheroid_rate(a, c, LAM)
    D, I_xi, M = np.diag([a, a, c]), 0.1 * np.eye(3) + 0.002 * S, 2.0
    t = np.linspace(0.0, 10.0, 201)
    A0, Adot0 = D, omega * JZ @ D
    _, I, L = ode_moments(t, D @ I_xi @ D.T, A0, Adot0, LAM, 2.0)
    done = compare_affine(t, I, L * M, M, A0, Adot0, LAM, 2.0)
    assert done.max_eigenvalue_error < 1e-12 and abs(done.rotation_error) < 1e-9
    assert np.nanmax(done.axis_angle) < 1e-6
    assert np.allclose(done.ode_rate[:, 2], omega, rtol=2e-3)  # (I_xi a little anisotropic)
    slow = compare_affine(0.99 * t, I, 0.99 * L * M, M, A0, Adot0, LAM, 2.0)
    assert abs(slow.rotation_error) > 5e-3
    A0, Adot0 = TUMBLING
    _, I, L = ode_moments(t, A0 @ I_xi @ A0.T, A0, Adot0, LAM, 2.0)
    assert compare_affine(t, I, L * M, M, A0, Adot0, LAM, 2.0).max_eigenvalue_error < 1e-12
    assert compare_affine(1.01 * t, I, L * M, M, A0, Adot0, LAM, 2.0).max_eigenvalue_error > 1e-3


def small(name, **changes):
    """A built-in scene cut to a few steps at a small N."""
    raw = load_scene(name).raw
    raw = dict(raw, initial=dict(raw["initial"], N=500), time=dict(raw["time"], t_end=0.05),
               output=dict(raw["output"], snapshot_interval=0.0, plot=False))
    for section, values in changes.items():
        raw[section] = dict(raw.get(section, {}), **values)
    return raw


def test_deform_and_velocity_gradient_map_the_first_state(in_tmp):
    """The tumbling scene's first row of diagnostics.csv: I(0) = A(0) I_xi A(0)^T of the
    undeformed lattice, and L(0) that of v = A'(0) xi (the lattice at rest, about its
    centre of mass)."""
    raw = small("tumbling")
    run_scene(dict(raw, initial={k: v for k, v in raw["initial"].items()
                                 if k not in ("deform", "velocity_gradient")}), outdir="plain")
    run_scene(raw, outdir="deformed")
    t, I, L = moments_history(read_columns(in_tmp / "deformed" / "diagnostics.csv"))
    _, I_xi, L_xi = moments_history(read_columns(in_tmp / "plain" / "diagnostics.csv"))
    A0, Adot0 = TUMBLING
    assert np.allclose(I[0], A0 @ I_xi[0] @ A0.T, rtol=0, atol=1e-12)
    S_ = A0 @ I_xi[0] @ Adot0.T * 2.0  # sum m x v^T
    assert np.allclose(L[0], [S_[1, 2] - S_[2, 1], S_[2, 0] - S_[0, 2], S_[0, 1] - S_[1, 0]], atol=1e-12)
    assert np.allclose(L_xi[0], 0.0) and np.max(np.abs(L[0])) > 0.01


@pytest.mark.parametrize("name", ["quadrupole", "rotating-spheroid", "tumbling"])
def test_affine_scenes_run_and_state_their_ode_error(in_tmp, name):
    """Each affine scene runs a few steps from the CLI and prints its I(t) error against
    the ODE and its density error against the affine solution, not the sphere."""
    (in_tmp / "s.toml").write_text(dump_toml(small(name)))
    done = subprocess.run([sys.executable, "-m", "toystar", "run", "s.toml", "-o", "out"],
                          capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    assert "affine start: I(t)'s eigenvalues within" in done.stdout
    assert "density error against the affine solution" in done.stdout
    summary = json.loads((in_tmp / "out" / "summary.json").read_text())
    assert summary["affine_max_eigenvalue_error"] < 0.02
    # pair forces along the pair and a central gravity: leapfrog keeps L to round-off
    _, _, L = moments_history(read_columns(in_tmp / "out" / "diagnostics.csv"))
    assert np.max(np.abs(L - L[0])) < 1e-9 * max(np.max(np.abs(L[0])), 1e-3)
    # against the affine solution, not the sphere, which is further off (measured at
    # N = 500 after 10 steps: rms 3.7 % against 5.1, 15.3 and 4.9 % for the three scenes;
    # the rest is the small lattice's own smoothing error)
    final = load_snapshot(in_tmp / "out" / "final.hdf5")
    sphere, _ = density_error(final["Coordinates"], final["Masses"], final["Density"], final.profile, 0.6)
    assert summary["density_rms_error"] < 0.85 * sphere
    # redrawn from the files (toystar plot OUTDIR or SNAPSHOT), the star is mapped back
    # by the same A(t_end), solved again from the scene the snapshot records
    A_end = snapshot_deformation(in_tmp / "out" / "final.hdf5")
    assert np.allclose(A_end, summary["affine_A_end"], rtol=0, atol=1e-9)
    assert np.linalg.norm(A_end - np.eye(3)) > 0.05  # a deformed star, not the sphere
    # the bundle a student mails in says it too
    done = subprocess.run([sys.executable, "-m", "toystar", "bundle", "out", "-o", "b.zip"],
                          capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    with zipfile.ZipFile(in_tmp / "b.zip") as z:
        text = z.read(next(n for n in z.namelist() if n.endswith("SUMMARY.txt"))).decode()
    assert "affine start: I(t)'s eigenvalues within" in text and "against the affine solution" in text


def test_rotate_auto_starts_the_steady_spheroid():
    """[initial.rotate] a = 1.2 with c and omega "auto": A(0) = diag(1.2, 1.2, 0.8855),
    A'(0) = 0.9572 Jz A(0)."""
    from toystar.simulation.affine_start import affine_start

    start = affine_start(load_scene("rotating-spheroid"))
    c = spheroid_axis(1.2, 2.0)
    assert np.allclose(start.A0, np.diag([1.2, 1.2, c]))
    assert np.allclose(start.Adot0, spheroid_rate(1.2, c, linear_gravity_constant(2.0, 0.75, 0.1, 1.0)) * JZ @ start.A0)


@pytest.mark.parametrize("initial, message", [
    ({"deform": [[1, 0], [0, 1]]}, "[initial] deform must be a 3x3 matrix"),
    ({"deform": [[1, 0, 0], [0, 1, 0], [0, 0, "x"]]}, "[initial] deform must be a 3x3 matrix"),
    ({"deform": [[1, 0, 0], [0, 1, 0], [0, 0, 0]]}, "[initial] deform must have det > 0"),
    ({"deform": [[1, 0, 0], [0, 1, 0], [0, 0, -1]]}, "[initial] deform must have det > 0"),
    ({"deform": [[1, 0, 0], [0, 1, 0], [1, 0, 1e-9]]}, "[initial] deform is nearly singular"),
    ({"velocity_gradient": [[0, 0, 0]]}, "[initial] velocity_gradient must be a 3x3 matrix"),
    ({"rotate": {"a": 1.2, "omega": "fast"}}, "[initial.rotate] omega must be"),
    ({"rotate": {"a": 0.8}}, "[initial.rotate] omega = \"auto\": a rotating spheroid needs a > c"),
    ({"rotate": {"a": 1.2}, "deform": [[1, 0, 0], [0, 1, 0], [0, 0, 1]]}, "give either deform or [initial.rotate]"),
])
def test_bad_affine_options_are_one_line_errors(in_tmp, initial, message):
    """A wrong shape, a singular, reflecting or nearly singular A(0), a bad rotate: one
    line naming the key, exit 2, nothing written."""
    s = scene(initial=initial)
    (in_tmp / "bad.toml").write_text(dump_toml(s))
    done = subprocess.run([sys.executable, "-m", "toystar", "run", "bad.toml", "-o", "out"],
                          capture_output=True, text=True)
    assert done.returncode == 2, done.stderr
    assert done.stderr.count("\n") == 1 and "Traceback" not in done.stderr
    assert message in done.stderr and "bad.toml" in done.stderr
    assert not (in_tmp / "out").exists()


def test_relaxed_start_is_nearer_sph_equilibrium_than_the_lattice(in_tmp):
    """toystar relax: the lattice damped into SPH's own equilibrium and written at rest.
    Left alone, it moves far less than the raw lattice does (whose density is the
    analytic profile's, not SPH's): the kinetic energy it gains in t = 1 is a fraction of
    the raw lattice's."""
    eye = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]
    (in_tmp / "q.toml").write_text(dump_toml(small("quadrupole", time={"t_end": 3.0, "dt": 0.01})))
    done = subprocess.run([sys.executable, "-m", "toystar", "relax", "q.toml", "-o", "relaxed.dat", "--time", "3"],
                          capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    relaxed = np.loadtxt(in_tmp / "relaxed.dat")
    assert relaxed.shape[1] == 7 and np.all(relaxed[:, 3:6] == 0.0)
    gained = {}
    for name, extra in (("raw", {}), ("relaxed", {"file": "relaxed.dat"})):
        raw = small("quadrupole", time={"t_end": 1.0, "dt": 0.01}, initial=dict(extra, deform=eye))
        run_scene(raw, outdir=name)
        gained[name] = np.max(read_columns(in_tmp / name / "diagnostics.csv")["E_kinetic"])
    assert gained["relaxed"] < 0.2 * gained["raw"], gained


@pytest.mark.slow
def test_deformed_star_without_its_ode_says_its_density_error_means_nothing(in_tmp):
    """A deformed self-gravitating star has no affine ODE here: the summary's density
    error is against the spherical Lane-Emden profile and its line says so."""
    raw = small("lane-emden", initial={"deform": [[1.1, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]})
    (in_tmp / "s.toml").write_text(dump_toml(raw))
    done = subprocess.run([sys.executable, "-m", "toystar", "run", "s.toml", "-o", "out"],
                          capture_output=True, text=True)
    assert done.returncode == 0, done.stderr
    line = next(k for k in done.stdout.splitlines() if "interior density error" in k)
    assert "against the undeformed profile, not meaningful" in line
    assert "affine start" not in done.stdout


def test_tumbling_strong_scene_reaches_the_strong_deformations_its_header_says():
    """The tumbling-strong scene's exact ODE (its A(0), A'(0) and lambda as a run reads
    them) takes the singular values of A below 0.75 and above 1.3 within t <= 10, where
    the tumbling scene stays within 0.88-1.135: the strong case the schemes are measured on."""
    from toystar.simulation.affine_start import affine_ode

    t = np.linspace(0.0, 10.0, 1001)
    ranges = {}
    for name in ("tumbling-strong", "tumbling"):
        A0, Adot0, lam, gamma, nu = affine_ode(load_scene(name))
        assert nu == 0.0 and lam == pytest.approx(LAM, rel=1e-12)
        A, _ = solve_affine(t, A0, Adot0, lam, gamma, max_step=1e-2)  # RK4: 1e-8, ample here
        sv = np.linalg.svd(A, compute_uv=False)
        ranges[name] = (sv.min(), sv.max(), np.linalg.det(A).min(), np.linalg.det(A).max())
    lo, hi, det_lo, det_hi = ranges["tumbling-strong"]
    assert lo <= 0.75 and hi >= 1.3, ranges  # measured 0.730 and 1.363
    assert 0.88 < det_lo and det_hi < 1.3  # det A 0.886-1.283: no collapse, no runaway
    assert ranges["tumbling"][0] > 0.85 and ranges["tumbling"][1] < 1.15
    # the header's figures are the ODE's
    header = builtin_scenes()["tumbling-strong"].read_text()
    assert f"{lo:.3f}-{hi:.3f}" in header and f"{det_lo:.3f}-{det_hi:.3f}" in header


@pytest.mark.slow
def test_tumbling_strong_runs_stably_and_follows_its_ode_at_first(in_tmp):
    """The tumbling-strong scene at N = 1000 to t = 1 (200 steps): I(t)'s eigenvalues move
    by tens of per cent and the run follows the ODE's to a small part of that, the energy
    is kept to 1e-3 and the angular momentum to round-off (pair forces along the pair, a
    central gravity)."""
    from toystar.simulation.affine_start import affine_ode

    raw = small("tumbling-strong", initial={"N": 1000}, time={"t_end": 1.0})
    summary = run_scene(raw, outdir="out").summary
    columns = read_columns(in_tmp / "out" / "diagnostics.csv")
    t, I, L = moments_history(columns)
    done = compare_affine(t, I, L, 2.0, *affine_ode(load_scene("tumbling-strong")))
    moved = np.max(np.abs(done.ode_eigenvalues / done.ode_eigenvalues[0] - 1.0))
    # measured: the eigenvalues move by up to 59 %, the run is off by 3.2 % (N = 1000, raw lattice)
    assert moved > 0.3 and done.max_eigenvalue_error < 0.1 * moved, (moved, done.max_eigenvalue_error)
    assert done.max_eigenvalue_error == pytest.approx(summary["affine_max_eigenvalue_error"], rel=1e-9)
    E = columns["E_total"]
    assert np.max(np.abs(E - E[0])) < 1e-3 * abs(E[0])
    assert np.max(np.abs(L - L[0])) < 1e-9 * np.max(np.abs(L[0]))
