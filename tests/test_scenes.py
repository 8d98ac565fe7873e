"""Built-in scenes: each runs from the CLI and matches its known answer."""

import subprocess
import sys
from math import asin, cos, exp, sin, sqrt

import numpy as np
import pytest
from scenes import ROOT_PARAMS

from toystar.analysis.diagnostics import density_error
from toystar.io.snapshots import load_snapshot
from toystar.physics.polytrope import ToyStarProfile, linear_gravity_constant
from toystar.simulation.driver import run_scene
from toystar.simulation.scene import builtin_scenes, dump_toml, load_scene

SCENES = ["breathing", "collision-fast", "collision", "damped-harmonic", "free-expansion", "harmonic", "lane-emden",
          "polytrope-n1.5", "quadrupole", "rotating-spheroid", "toystar", "tumbling-strong", "tumbling", "undamped"]
LAM = linear_gravity_constant(2.0, 0.75, 0.1, 1.0)


def diagnostics(outdir):
    return np.genfromtxt(outdir / "diagnostics.csv", delimiter=",", names=True)


def test_scenes_are_listed_with_a_line_each():
    done = subprocess.run([sys.executable, "-m", "toystar", "scenes"], capture_output=True, text=True)
    assert done.returncode == 0
    lines = done.stdout.strip().splitlines()
    assert [line.split()[0] for line in lines] == SCENES == list(builtin_scenes())
    assert all(len(line.split()) > 4 for line in lines)
    # the default scene is the production run of params.toml
    assert (builtin_scenes()["toystar"].read_text() == ROOT_PARAMS.read_text())


@pytest.mark.parametrize("bad, message", [
    ("[effects.presure]\nh = 0.2\n",
     "unknown effect 'presure' (did you mean 'pressure'?) "
     "(valid: pressure, linear_gravity, self_gravity, damping, viscosity)"),
    ("[effects.damping]\nmu = 0.1\n", "[effects.damping] unknown key 'mu'"),
    ("[effects.pressure]\nkernel = \"gauss\"\n", "[effects.pressure] kernel must be one of"),
])
def test_typo_in_a_scene_is_one_line_error(in_tmp, bad, message):
    (in_tmp / "typo.toml").write_text(bad)
    done = subprocess.run([sys.executable, "-m", "toystar", "run", "typo.toml"],
                          capture_output=True, text=True)
    assert done.returncode == 2
    assert done.stderr.count("\n") == 1 and "Traceback" not in done.stderr
    assert message in done.stderr and "typo.toml" in done.stderr
    assert not (in_tmp / "output").exists()


def test_params_toml_is_the_built_in_sheet_scene():
    """Table 1 is written once: the built-in toystar scene. params.toml, the file a
    student runs, is a copy of it, byte for byte."""
    assert ROOT_PARAMS.read_bytes() == builtin_scenes()["toystar"].read_bytes()


def test_scene_without_pressure_does_no_density_sum_and_no_neighbour_search(in_tmp):
    """Cost follows the scene: a run of gravity and damping never imports the kernels,
    the pair terms or the neighbour search (so it cannot run them), and its state has
    no SPH fields."""
    code = ("import sys, json\n"
            "from toystar.simulation.driver import run_scene\n"
            "result = run_scene('damped-harmonic', outdir='out')\n"
            "print(json.dumps({'fields': sorted(result.state.fields), 'h': result.state.h is None,\n"
            "                  'rms': 'density_rms_error' in result.summary,\n"
            "                  'modules': sorted(m for m in sys.modules if m.startswith('toystar'))}))\n")
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    seen = __import__("json").loads(done.stdout.strip().splitlines()[-1])
    assert seen["fields"] == [] and seen["h"] and not seen["rms"]
    loaded = set(seen["modules"])
    for sph in ("toystar.physics.kernels", "toystar.physics.sph", "toystar.physics.reference",
                "toystar.neighbours.verlet", "toystar.neighbours.cells", "toystar.neighbours.loops"):
        assert sph not in loaded, sph
    assert "toystar.effects.linear_gravity" in loaded  # the test sees what ran


def test_harmonic_follows_the_oscillator_within_the_leapfrog_phase_error(in_tmp):
    """x'' = -w^2 x, w = sqrt(lambda). Kick-drift-kick leapfrog with step dt is the
    Stormer-Verlet recursion x_{k+1} - 2x_k + x_{k-1} = -(w dt)^2 x_k, solved exactly by
    x_k = x0 cos(W t_k) + D sin(W t_k) with sin(W dt/2) = w dt/2 (W = 2/dt asin(w dt/2),
    the numerical frequency) and D = v0 dt / sin(W dt) (from x_1 = x0 (1 - (w dt)^2/2) + v0 dt).
    Against the true x(t) = x0 cos(w t) + v0/w sin(w t) = A cos(w t - phi) the deviation
    is a phase shift (W - w) t of amplitude A = sqrt(x0^2 + (v0/w)^2) plus the amplitude
    change of the sine term, so at most
        A |W - w| t + |D - v0/w|,
    with W - w = w^3 dt^2/24 + O(dt^4) and D - v0/w = (v0/w) (w dt)^2/8 + O(dt^4):
    2.4e-4 of the amplitude at t = 20 for dt = 0.01."""
    result = run_scene("harmonic", outdir="out")
    x0 = load_snapshot(in_tmp / "out" / "snapshot_0000.hdf5")
    x0, v0 = x0["Coordinates"], x0["Velocities"]
    t, dt, w = 20.0, 0.01, sqrt(LAM)
    W = 2.0 / dt * asin(w * dt / 2.0)
    D = v0 * dt / sin(W * dt)
    exact = x0 * cos(w * t) + v0 / w * sin(w * t)
    discrete = x0 * cos(W * t) + D * sin(W * t)
    x = result.state.x
    assert np.allclose(x, discrete, rtol=0, atol=1e-11)  # leapfrog is what we think it is
    bound = np.sqrt(x0 ** 2 + (v0 / w) ** 2) * abs(W - w) * t + np.abs(D - v0 / w)
    deviation = np.abs(x - exact)
    assert np.all(deviation <= bound * (1 + 1e-6) + 1e-14)
    assert deviation.max() > 0.3 * bound.max()  # and the phase error really is of that size


def damped_oscillator(x0, v0, w, nu, t):
    """x'' + nu x' + w^2 x = 0 (underdamped)."""
    om = sqrt(w * w - nu * nu / 4.0)
    return exp(-nu * t / 2) * (x0 * cos(om * t) + (v0 + nu * x0 / 2) / om * sin(om * t))


def test_damped_harmonic_matches_the_damped_oscillator_to_second_order(in_tmp):
    """Gravity and damping: each half kick solves v' = a - nu v exactly at fixed a, and
    the drift x' = v exactly; their symmetric (Strang) composition stays 2nd order with
    the velocity-dependent force: halving dt must divide the error by 4."""
    scene = load_scene("damped-harmonic")
    nu, w = scene.effects["damping"]["nu"], sqrt(LAM)
    errors = []
    for dt in (0.04, 0.02, 0.01):
        raw = dict(scene.raw, time=dict(scene.raw["time"], dt=dt),
                   output=dict(scene.raw["output"], snapshot_interval=0.0, plot=False))
        result = run_scene(raw, outdir=f"out{dt}")
        first = load_snapshot(in_tmp / f"out{dt}" / "snapshot_0000.hdf5")
        exact = damped_oscillator(first["Coordinates"], first["Velocities"], w, nu, 20.0)
        errors.append(np.max(np.abs(result.state.x - exact)))
    orders = np.log2(np.array(errors[:-1]) / np.array(errors[1:]))
    assert np.all(np.abs(orders - 2.0) < 0.1), orders
    assert errors[-1] < 1e-4 * 0.75


def test_free_expansion_conserves_momentum_centre_of_mass_and_energy(in_tmp):
    """Pressure alone: pair forces are equal and opposite, so momentum and the centre of
    mass (at the origin: the body is centred) stay zero to round-off. E_kin + E_int of
    SPH with summation density and the symmetric force is conserved exactly in
    continuous time; leapfrog at dt = 0.01 keeps it to 2.7e-4 (measured); bound 1e-3."""
    result = run_scene("free-expansion", outdir="out")
    d = diagnostics(in_tmp / "out")
    mv = np.sum(result.state.m[:, None] * np.abs(result.state.v))
    for axis in "xyz":
        assert np.max(np.abs(d[f"p_{axis}"])) < 1e-14 * mv
        assert np.max(np.abs(d[f"com_{axis}"])) < 1e-14
    E = d["E_kinetic"] + d["E_internal"]
    assert d["E_kinetic"][-1] > 0.5 * E[0]  # most of the heat went into expansion
    assert np.max(np.abs(E - E[0])) < 1e-3 * E[0]


def test_undamped_energy_stays_bounded_with_leapfrog_and_drifts_with_euler(in_tmp):
    """nu = 0 for t = 50. Leapfrog is symplectic: its energy error oscillates without
    secular growth (measured max 8.7e-5, first- and last-quarter means equal to 1e-6).
    Explicit Euler gains energy every orbit (measured: +390 % by t = 50)."""
    scene = load_scene("undamped")
    out = {}
    for integrator in ("leapfrog", "euler"):
        raw = dict(scene.raw, time=dict(scene.raw["time"], integrator=integrator),
                   output=dict(scene.raw["output"], snapshot_interval=0.0, plot=False))
        run_scene(raw, outdir=integrator)
        d = diagnostics(in_tmp / integrator)
        assert d["t"][-1] == pytest.approx(50.0)
        out[integrator] = (d["E_total"] - d["E_total"][0]) / d["E_total"][0]
    lf, eu = out["leapfrog"], out["euler"]
    quarter = len(lf) // 4
    assert np.max(np.abs(lf)) < 5e-4
    assert abs(lf[-quarter:].mean() - lf[:quarter].mean()) < 0.1 * np.max(np.abs(lf))
    assert eu[-quarter:].mean() > 5 * eu[:quarter].mean() > 0  # secular drift
    assert eu[-1] > 100 * np.max(np.abs(lf))


def test_collision_conserves_mass_and_momentum_and_merges_onto_the_analytic_star(in_tmp):
    """Two centred half-mass stars with opposite velocities: the system's centre of mass
    is at the origin with zero momentum, so the linear gravity sum -lambda M x_com and
    the pressure and viscosity pair forces leave the momentum at zero to round-off. The
    merged star relaxes onto the analytic profile of the total mass M = 2 (measured rms
    0.70 % at t = 30 with the scene's Cullen-Dehnen switch, 0.58 % with a constant alpha;
    2.83 % without the viscosity)."""
    result = run_scene("collision", outdir="out")
    d = diagnostics(in_tmp / "out")
    state = result.state
    assert state.m.sum() == pytest.approx(2.0, rel=1e-15)
    assert np.all(np.abs([d["p_x"], d["p_y"], d["p_z"]]) < 1e-12)
    mid = load_snapshot(in_tmp / "out" / "snapshot_0008.hdf5")
    err_mid, _ = density_error(mid["Coordinates"], mid["Masses"], mid["Density"], mid.profile, 0.6)
    assert result.summary["density_rms_error"] < 0.01 and err_mid > 0.04
    assert result.summary["outer_radius"] < 0.8


def test_polytrope_n15_relaxes_onto_its_own_profile(in_tmp):
    """n = 1.5: lambda from the formula for n = 1.5, and the star settles onto
    rho(r) = [lambda/(2K(1+n)) (R^2 - r^2)]^1.5 (measured rms 5.65 % of rho(0) at t = 20:
    the steeper centre is smoothed more by h = 0.2 than the n = 1 star)."""
    result = run_scene("polytrope-n1.5", outdir="out")
    lam15 = linear_gravity_constant(2.0, 0.75, 0.1, 1.5)
    assert result.summary["lambda"] == pytest.approx(lam15, rel=1e-14)
    assert abs(lam15 - LAM) > 0.1
    assert result.summary["density_rms_error"] < 0.065
    # the error against the n = 1 profile is far larger: it really is its own profile
    scene = load_scene("polytrope-n1.5")
    wrong, _ = density_error(result.state.x, result.state.m, result.state.fields["density"],
                             ToyStarProfile(dict(scene.star, n=1.0), LAM), 0.6)
    assert wrong > 2 * result.summary["density_rms_error"]


def test_every_builtin_scene_runs_from_the_cli(in_tmp):
    """Each scene, cut to five steps, runs by name through the CLI."""
    for name in SCENES:
        scene = load_scene(name)
        dt = scene.time["dt"]
        raw = dict(scene.raw, time=dict(scene.raw["time"], t_end=5 * dt if dt != "auto" else 0.05))
        (in_tmp / f"{name}.toml").write_text(dump_toml(raw))
        done = subprocess.run([sys.executable, "-m", "toystar", "run", f"{name}.toml", "-o", f"out-{name}"],
                              capture_output=True, text=True)
        assert done.returncode == 0, done.stderr
        assert load_snapshot(in_tmp / f"out-{name}" / "final.hdf5").step == 5
