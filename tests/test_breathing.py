"""The breathing mode (docs/physics.md, "The breathing mode"): the ODE
R'' = lambda R0 (R0/R)^(1+3/n) - lambda R - nu R', the rms radius of the profile, and the
SPH star of the built-in breathing scene against the ODE."""

import shutil
from math import exp, pi, sqrt

import numpy as np
import pytest

from toystar.analysis.breathing import compare_breathing, rms_radius_history
from toystar.physics.breathing import breathing_energy, breathing_period, breathing_radius, rms_radius_of_profile
from toystar.physics.polytrope import ToyStarProfile, analytic_density, linear_gravity_constant
from toystar.physics.sampling import sample_profile
from toystar.simulation.driver import run_scene
from toystar.simulation.scene import load_scene

LAM = linear_gravity_constant(2.0, 0.75, 0.1, 1.0)


@pytest.mark.parametrize("n", [0.5, 1.0, 1.5, 3.0])
def test_mass_weighted_rms_radius_of_the_profile_is_3R2_over_2n_plus_5(n):
    r = np.linspace(0.0, 0.75, 400001)
    rho = analytic_density(r, 2.0, 0.75, 0.1, n)
    r2 = np.trapezoid(rho * r ** 4, r) / np.trapezoid(rho * r ** 2, r)
    assert sqrt(r2) == pytest.approx(rms_radius_of_profile(0.75, n), rel=1e-6)


def test_small_oscillations_have_omega2_lambda_3gamma_minus_1():
    """Table 1: omega^2 = lambda (3 gamma - 1) = 5 lambda, period 1.981; the ODE's period
    at amplitude 1e-4 (from its upward zero crossings of x - 1) agrees to 1e-6."""
    assert breathing_period(LAM, 1.0) == pytest.approx(2 * pi / sqrt(5 * LAM)) == pytest.approx(1.981, abs=5e-4)
    t = np.linspace(0.0, 10.0, 20001)
    x, _ = breathing_radius(t, 1.0 + 1e-4, LAM, 1.0)
    s = x - 1.0
    up = np.flatnonzero((s[:-1] < 0) & (s[1:] >= 0))
    crossings = t[up] - s[up] * (t[up + 1] - t[up]) / (s[up + 1] - s[up])
    assert np.diff(crossings) == pytest.approx(breathing_period(LAM, 1.0), rel=1e-6)


def test_ode_conserves_its_energy_and_converges_at_4th_order():
    """nu = 0, x0 = 1.15 (the breathing scene) over four periods: RK4's error in x falls
    16-fold per halving of the step; its energy v^2/2 + lambda (x^2/2 + (n/3) x^(-3/n))
    stays to 1e-10 at the default step."""
    t = np.linspace(0.0, 8.0, 81)  # 0.1 apart: steps of exactly 0.05 and 0.025
    exact, _ = breathing_radius(t, 1.15, LAM, 1.0, max_step=1e-4)
    errors = [np.max(np.abs(breathing_radius(t, 1.15, LAM, 1.0, max_step=s)[0] - exact)) for s in (0.05, 0.025)]
    assert errors[0] / errors[1] == pytest.approx(16.0, rel=0.15)
    x, v = breathing_radius(t, 1.15, LAM, 1.0)
    E = breathing_energy(x, v, LAM, 1.0)
    assert np.max(np.abs(E - E[0])) < 1e-10 * E[0]
    assert np.max(np.abs(x - exact)) < 1e-10
    # the turning points: x swings from 1.15 to the other root of V(x) = V(1.15), 0.874
    assert x.min() == pytest.approx(0.874, abs=2e-3) and x.max() == pytest.approx(1.15, abs=1e-9)


def test_damped_small_oscillations_decay_as_exp_minus_nu_t_over_2():
    nu = 0.1
    T = 2 * pi / sqrt(5 * LAM - nu * nu / 4)
    t = np.array([0.0, 10 * T])  # ten damped periods: back at a maximum
    x, _ = breathing_radius(t, 1.0 + 1e-5, LAM, 1.0, nu=nu, v0=-nu / 2 * 1e-5)
    assert (x[1] - 1.0) / 1e-5 == pytest.approx(exp(-nu * t[1] / 2), rel=1e-4)


def test_random_sample_of_the_profile_has_its_rms_radius():
    """The sample's rms radius scatters about sqrt(3R^2/7) by its sampling error,
    sqrt(var(r^2)/N)/(2<r^2>) = 0.27/sqrt(N) (0.43 % at N = 4000): at N = 10^5 within
    3.3 sigma (0.28 %)."""
    x, _, m = sample_profile(100000, ToyStarProfile({"n": 1.0, "K": 0.1, "R": 0.75, "M": 2.0}, LAM), 2.0, 9)
    r = sqrt(np.sum(m * np.sum(x * x, axis=1)) / m.sum())
    assert r == pytest.approx(rms_radius_of_profile(0.75, 1.0), rel=0.0028)


def breathing_run(outdir, **initial_and_pressure):
    raw = load_scene("breathing").raw
    initial = {k: v for k, v in initial_and_pressure.items() if k != "h"}
    pressure = dict(raw["effects"]["pressure"], **({"h": initial_and_pressure["h"]} if "h" in initial_and_pressure
                                                   else {}))
    raw = dict(raw, initial=dict(raw["initial"], **initial), output=dict(raw["output"], plot=False),
               effects=dict(raw["effects"], pressure=pressure))
    run_scene(raw, outdir=outdir)
    t, r = rms_radius_history(outdir)
    return compare_breathing(t, r, 0.75, LAM, 1.0)


def test_breathing_scene_follows_the_exact_solution(in_tmp):
    """The built-in scene (N = 4000 drawn at random from the profile, stretched by 1.15,
    h = 0.126 fixed, four periods): SPH follows R(t)/R0 within 4.0 % (measured; 4.1-4.6 %
    for seeds 1-3): with fixed h the star compresses less deeply (0.907 against 0.874).
    The stretch-mapped lattice at h = 0.16 follows it within 1.7 % (measured). The rms
    radius of the diagnostics equals the one computed from the snapshots."""
    random = breathing_run("random")
    assert random.max_error < 0.05
    assert random.measured.min() < 0.93 and random.ode.min() == pytest.approx(0.874, abs=2e-3)
    lattice = breathing_run("lattice", distribution="lattice", h=0.16)
    assert lattice.max_error < 0.022
    t_diag, r_diag = rms_radius_history("random")
    (in_tmp / "random" / "diagnostics.csv").unlink()  # the snapshots' way
    t_snap, r_snap = rms_radius_history("random")
    assert len(t_snap) == 9 and np.allclose(r_snap, np.interp(t_snap, t_diag, r_diag), rtol=1e-10, atol=0)
    shutil.rmtree("lattice")
