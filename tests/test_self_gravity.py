"""Self-gravity (issue 14): the softened force law is the SPH kernel's, the tree agrees
with the direct sum as its opening angle promises, the n = 1 Lane-Emden star relaxes
onto rho_c sin(xi)/xi, and without damping energy is conserved to the integrator's
order."""

import copy
import os
import subprocess
import sys
import tomllib
from math import pi
from pathlib import Path

import numpy as np
import pytest
from test_bad_input import fails_cleanly

from toystar.io.diagnostics_file import read_columns
from toystar.physics import CUBIC_SPLINE
from toystar.physics.gravity import acceleration_direct, potential_direct, softened_force_factor, softened_potential
from toystar.physics.gravity_tree import tree_gravity
from toystar.physics.kernels import kernel_w
from toystar.physics.polytrope import LaneEmdenProfile, lane_emden, sample_ball
from toystar.simulation.driver import run_scene
from toystar.simulation.scene import builtin_scenes

LANE_EMDEN = tomllib.loads(builtin_scenes()["lane-emden"].read_text())


def test_softening_is_the_sph_kernel_mass():
    """g(r) r^3 is the fraction of a cubic-spline kernel's mass inside r, and f(r) its
    potential: both from the SPH kernel itself, integrated numerically."""
    h = 0.3
    s = np.linspace(0.0, 2.0 * h, 600001)  # a step of 1e-6: every r below on the grid
    w = np.array([kernel_w(si, h, CUBIC_SPLINE) for si in s])
    enclosed = np.concatenate(([0.0], np.cumsum(0.5 * (w[1:] * s[1:] ** 2 + w[:-1] * s[:-1] ** 2) * np.diff(s))))
    enclosed *= 4.0 * pi
    # phi(r) = -1/(2h) - integral_r^(2h) M(<s)/s^2 ds
    field = np.divide(enclosed, s ** 2, out=np.zeros_like(s), where=s > 0)
    outside = np.concatenate((np.cumsum((0.5 * (field[1:] + field[:-1]) * np.diff(s))[::-1])[::-1], [0.0]))
    for r in (0.01, 0.1, 0.15, 0.2, 0.29, 0.45):
        k = int(round(r / s[1]))
        assert s[k] == pytest.approx(r, rel=1e-12)
        assert softened_force_factor(r, h) * r ** 3 == pytest.approx(enclosed[k], rel=1e-6, abs=1e-10)
        assert softened_potential(r, h) == pytest.approx(-1.0 / (2 * h) - outside[k], rel=1e-6)
    assert enclosed[-1] == pytest.approx(1.0, rel=1e-9)


def test_direct_sum_is_newton_beyond_the_softening_and_conserves_momentum():
    x = np.array([[0.0, 0.0, 0.0], [2.0, 0.0, 0.0], [0.05, 0.1, 0.0]])
    m = np.array([1.0, 3.0, 0.5])
    h = np.array([0.2, 0.2, 0.2])
    a = np.zeros((3, 3))
    acceleration_direct(x, m, h, 2.0, a)
    # particle 1 is far from both: the plain 1/r^2 law
    d = x[1] - x[[0, 2]]
    expect = -2.0 * (m[[0, 2], None] * d / np.linalg.norm(d, axis=1)[:, None] ** 3).sum(axis=0)
    assert a[1] == pytest.approx(expect, rel=1e-14)
    assert np.abs((m[:, None] * a).sum(axis=0)).max() < 1e-14  # equal and opposite pairs
    phi = potential_direct(x, m, h, 2.0)
    assert phi[1] == pytest.approx(-2.0 * sum(m[j] / np.linalg.norm(x[1] - x[j]) for j in (0, 2)), rel=1e-14)


def _errors(x, m, h, thetas):
    exact = np.zeros_like(x)
    acceleration_direct(x, m, h, 1.0, exact)
    phi_exact = potential_direct(x, m, h, 1.0)
    scale = np.sqrt(np.mean(np.sum(exact ** 2, axis=1)))
    out = []
    for theta in thetas:
        a, phi = tree_gravity(x, m, h, 1.0, theta, True, potential=True)
        out.append((np.sqrt(np.mean(np.sum((a - exact) ** 2, axis=1))) / scale,
                    float(np.max(np.abs(phi - phi_exact) / np.abs(phi_exact)))))
    return out


def test_tree_error_falls_as_theta_squared():
    """The tree against the direct sum in a uniform ball of 4000 particles softened by
    H = 0.126: rms force error (of the rms |a|) measured 0.011 %, 0.099 %, 0.55 % at theta
    = 0.25, 0.5, 1 (0.31 % at 0.7); the fitted order is about 3 (the quadrupole
    moments' error ~ (s/d)^3). The monopole-only walk before measured 0.054 %, 0.45 %,
    1.53 %, order 2.5."""
    x, _, m = sample_ball(4000, 0.75, 2.0, 1)
    thetas = (0.25, 0.5, 1.0)
    errors = _errors(x, m, np.full(4000, 0.126), thetas)
    force = [e[0] for e in errors]
    assert force[1] < 0.002  # theta = 0.5, the default
    assert force[0] < force[1] < force[2] < 0.01
    order = np.polyfit(np.log(thetas), np.log(force), 1)[0]
    assert 2.5 < order < 3.5, order
    assert all(e[1] < 0.01 for e in errors)  # the potential, at every particle
    # a tiny angle opens every cell: the direct sum to round-off
    force, potential = _errors(x, m, np.full(4000, 0.126), (0.005,))[0]
    assert force < 1e-12 and potential < 1e-12
    # the potential alone (the energy diagnostics' call) is the same potential
    a, phi = tree_gravity(x, m, np.full(4000, 0.126), 1.0, 0.5, True, potential=True)
    alone, phi_alone = tree_gravity(x, m, np.full(4000, 0.126), 1.0, 0.5, False, potential=True, forces=False)
    assert alone is None and np.array_equal(phi, phi_alone)


def test_tree_gives_the_same_result_serial_and_parallel():
    x, _, m = sample_ball(3000, 0.75, 2.0, 5)
    h = np.full(3000, 0.1)
    a1, p1 = tree_gravity(x, m, h, 1.0, 0.5, False, potential=True)
    a2, p2 = tree_gravity(x, m, h, 1.0, 0.5, True, potential=True)
    assert np.array_equal(a1, a2) and np.array_equal(p1, p2)


def test_lane_emden_function():
    """theta_n against its known first zeros (Chandrasekhar's table), and the n = 1 star
    of the lane-emden scene: R = 0.75, rho_c = pi M/(4 R^3) = 3.72."""
    for n, xi_1, slope in ((1.5, 3.65375, 0.20330), (3.0, 6.89685, 0.04243), (4.0, 14.97155, 0.00802)):
        _, _, z, s = lane_emden(n)
        assert z == pytest.approx(xi_1, abs=2e-5) and s == pytest.approx(slope, abs=2e-5)
    star = dict(LANE_EMDEN["star"])
    profile = LaneEmdenProfile(star, 1.0)
    assert profile.radius == pytest.approx(0.75, rel=1e-9)
    assert profile.central_density == pytest.approx(pi * 2.0 / (4 * 0.75 ** 3), rel=1e-9)
    r = np.linspace(0.0, 0.75, 2001)
    rho = profile.density(r)
    assert np.sum(0.5 * (rho[1:] * r[1:] ** 2 + rho[:-1] * r[:-1] ** 2) * np.diff(r)) * 4 * pi == \
        pytest.approx(2.0, rel=1e-6)


@pytest.mark.slow
def test_lane_emden_star_relaxes_onto_its_profile(in_tmp):
    """The built-in scene (N = 4000, pressure + tree gravity + damping nu = 2, from the
    stretch-mapped lattice on the profile): the interior rms error against
    rho_c sin(xi)/xi, measured 0.83 % of rho_c at t = 3 (from the uniform ball it was
    0.99 % at t = 20), with the star at rest."""
    s = copy.deepcopy(LANE_EMDEN)
    s["output"].update(plot=False, snapshot_interval=0.0)
    result = run_scene(s, outdir="out")
    summary = result.summary
    assert summary["density_error_radius"] == pytest.approx(0.6)
    assert summary["density_rms_error"] < 0.01
    assert summary["central_density"] == pytest.approx(3.72, rel=0.05)
    # settled: the fall of the outer layers (kinetic energy up to 0.0096) damped out
    assert summary["energy"]["kinetic"] < 1e-3


def _undamped(method, dt, tmp):
    s = copy.deepcopy(LANE_EMDEN)
    s["initial"].update(N=500, distribution="ball")  # the collapse of a uniform ball, not the scene's lattice
    s["effects"].pop("damping")
    s["effects"]["pressure"]["h"] = 0.25
    s["effects"]["self_gravity"]["method"] = method
    s["time"].update(dt=dt, t_end=2.0)
    s["output"].update(plot=False, snapshot_interval=0.0, diagnostics_every=int(round(0.1 / dt)))
    run_scene(s, outdir=tmp / f"{method}-{dt}")
    d = read_columns(tmp / f"{method}-{dt}" / "diagnostics.csv")
    return d, float(np.max(np.abs(d["E_total"] - d["E_total"][0])) / abs(d["E_total"][0]))


def test_energy_is_conserved_to_second_order_without_damping(tmp_path):
    """The collapse of a uniform ball (500 particles, kinetic energy up to 0.44) with the
    direct sum: the largest energy error falls 4x per halving of dt (measured 1.2e-3,
    2.9e-4, 7.3e-5 at dt = 0.02, 0.01, 0.005) and momentum stays zero to round-off. The
    tree's own force error sets a floor instead (measured 3.3e-4 at theta = 0.5 and
    dt = 0.01; 1.1e-3 with monopoles only) and its momentum drifts to 1.6e-4 (6.8e-4
    with monopoles only): Barnes-Hut forces are not pairwise antisymmetric."""
    d1, e1 = _undamped("direct", 0.02, tmp_path)
    d2, e2 = _undamped("direct", 0.01, tmp_path)
    assert d1["E_kinetic"].max() > 0.4  # a real collapse, not a star at rest
    assert 3.5 < e1 / e2 < 4.5 and e2 < 5e-4
    assert np.abs([d2["p_x"], d2["p_y"], d2["p_z"]]).max() < 1e-14
    d3, tree = _undamped("tree", 0.01, tmp_path)
    assert tree < 8e-4
    assert np.abs([d3["p_x"], d3["p_y"], d3["p_z"]]).max() < 5e-4


@pytest.mark.parametrize("line, expected", [
    ("G = 0", "[effects.self_gravity] G must be > 0, got 0"),
    ("G = -1.0", "[effects.self_gravity] G must be > 0, got -1.0"),
    ("softening = -0.1", "[effects.self_gravity] softening must be >= 0, got -0.1"),
    ("theta = 0.0", "[effects.self_gravity] theta must be in (0, 1], got 0.0"),
    ("theta = 1.5", "[effects.self_gravity] theta must be in (0, 1], got 1.5"),
    ('method = "fmm"', "[effects.self_gravity] method must be one of 'tree', 'direct', got 'fmm'"),
    ('softening = "kernel"', '[effects.self_gravity] softening must be a number or "auto"'),
], ids=["G=0", "G<0", "eps<0", "theta=0", "theta>1", "method", "softening-str"])
def test_bad_self_gravity_values(in_tmp, capsys, line, expected):
    (in_tmp / "s.toml").write_text('[initial]\nN = 50\n[output]\ndir = "out"\n[effects.pressure]\n'
                                   f'[effects.self_gravity]\n{line}\n')
    fails_cleanly(in_tmp, capsys, ["run", "s.toml"], "s.toml: ", expected)


def test_auto_G_without_an_equilibrium_is_refused(in_tmp, capsys):
    """n >= 5 has no surface: no G holds such a star of radius R."""
    (in_tmp / "s.toml").write_text('[star]\nn = 6.0\n[initial]\nN = 50\n[output]\ndir = "out"\n'
                                   '[effects.pressure]\n[effects.self_gravity]\nG = "auto"\n')
    fails_cleanly(in_tmp, capsys, ["run", "s.toml"], '[effects.self_gravity] G = "auto": the polytrope formula '
                  "gives inf for [star] M = 2, R = 0.75, K = 0.1, n = 6 (a surface needs 0 < n < 5)")


def test_kernel_softening_needs_the_pressure_effect(in_tmp, capsys):
    (in_tmp / "s.toml").write_text('[initial]\nN = 50\n[output]\ndir = "out"\n[effects.self_gravity]\n')
    fails_cleanly(in_tmp, capsys, ["run", "s.toml"], "s.toml: [effects.self_gravity] softening = \"auto\"",
                  "needs [effects.pressure]")


def test_a_scene_without_self_gravity_loads_none_of_it(tmp_path):
    """The effect's class is in the registry (to check a scene's values), but its
    compiled force laws load only when a scene names it."""
    code = ("import sys; from scenes import scene; from toystar.simulation.driver import run_scene; "
            f"run_scene(scene(time={{'t_end': 0.05}}), outdir={str(tmp_path / 'out')!r}); "
            "print(sorted(m for m in sys.modules if m.startswith('toystar.physics.gravity')))")
    env = {**os.environ, "PYTHONPATH": str(Path(__file__).parent)}
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True,
                         cwd=str(tmp_path), env=env)
    assert out.stdout.strip() == "[]", out.stdout
    code = code.replace("scene(time={'t_end': 0.05})", "scene(time={'t_end': 0.05}, effects={'pressure': {}, "
                        "'self_gravity': {}})").replace(str(tmp_path / "out"), str(tmp_path / "out-self"))
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True,
                         cwd=str(tmp_path), env=env)
    # the tree's scene loads the tree alone (the direct sum's module only with method = "direct")
    assert out.stdout.strip() == "['toystar.physics.gravity_tree']", out.stdout
