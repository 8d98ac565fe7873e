"""Hard cases stay finite and physical: time-step limits, stiff damping, degenerate
particle sets, extreme K and n, a long undamped run, the pairing instability, and
the watchdog that stops a run that does blow up (issue 6)."""

import logging
import math
import subprocess
import sys
import textwrap
from math import pi, sqrt
from pathlib import Path

import h5py
import numpy as np
import pytest
from scenes import TABLE_1, scene

import toystar.effects as effects
from toystar.cli import main
from toystar.effects.base import Effect
from toystar.errors import NumericalError
from toystar.io.particles import write_particles
from toystar.io.snapshots import load_snapshot
from toystar.physics.polytrope import analytic_density, linear_gravity_constant, sample_ball
from toystar.simulation import driver
from toystar.simulation.scene import dump_toml

TESTS = Path(__file__).resolve().parent
LAM = linear_gravity_constant(2.0, 0.75, 0.1, 1.0)
W0_CUBIC = 8.0 / (pi * 0.2 ** 3)  # cubic spline W(0) for h = 0.2
TABLE_1_EFFECTS = TABLE_1["effects"]


def run_scene(*args, **kwargs):
    """Every test here runs its scenes into one folder (from_particles' tmp/out), each
    run replacing the last."""
    return driver.run_scene(*args, overwrite=True, **kwargs)


def from_particles(tmp, x, v, m, **changes):
    """A scene whose initial state is exactly (x, v, m), snapshots only at the ends."""
    write_particles(tmp / "particles.dat", np.asarray(x, float), np.asarray(v, float), np.asarray(m, float))
    changes.setdefault("output", {})
    changes["output"] = {"dir": str(tmp / "out"), "snapshot_interval": 0.0, **changes["output"]}
    return scene(initial={"file": str(tmp / "particles.dat"), "N": None, "seed": None}, **changes)


def damped_oscillator(x0, t, lam, nu):
    """x'' = -lam x - nu x', x(0) = x0, x'(0) = 0: x0 (r+ e^(r- t) - r- e^(r+ t)) / (r+ - r-)."""
    root = np.sqrt(complex(nu * nu - 4.0 * lam))
    rp, rm = (-nu + root) / 2.0, (-nu - root) / 2.0
    return (x0 * (rp * np.exp(rm * t) - rm * np.exp(rp * t)) / (rp - rm)).real


def diagnostics(outdir):
    return np.genfromtxt(outdir / "diagnostics.csv", delimiter=",", names=True)


# -- time-step limits -------------------------------------------------------------------

def test_too_large_fixed_dt_is_reported_with_the_limit_and_the_term(in_tmp, caplog):
    """The sheet's uniform ball at rest. The limits: half the acceleration scale
    sqrt(h/max|a|) and half the sound crossing h/max c (recomputed here from the initial
    snapshot), and the leapfrog's gravity bound 2/sqrt(lambda) = 1.41. The warning names
    the smallest (for this ball the acceleration term, about 0.086), and the estimate
    holds: undamped to t = 10, dt at the limit keeps the energy to 2 %, twice the limit
    loses it entirely (measured: runs break from 1.3-1.4 times the limit)."""
    x, v, m = sample_ball(1000, 0.75, 2.0, seed=42)
    undamped = {"pressure": {"h": 0.2}, "linear_gravity": {"lambda": "auto"}}
    start = None
    energy_error = {}
    for factor in (2.0, 1.0):
        caplog.clear()
        with caplog.at_level(logging.WARNING, logger="toystar"):
            if start is None:  # a first, one-step run tells the limit
                run_scene(from_particles(in_tmp, x, v, m, effects=undamped, time={"t_end": 0.01, "dt": 0.01}))
                start = load_snapshot(in_tmp / "out" / "snapshot_0000.hdf5")
                limits = {"0.5 x acceleration sqrt(h/|a|)":
                          0.5 * sqrt(0.2 / np.linalg.norm(start["Acceleration"], axis=1).max()),
                          "0.5 x sound crossing h/(c+|v|)": 0.5 * 0.2 / start["SoundSpeed"].max(),
                          "gravity (leapfrog": 2.0 / sqrt(LAM)}
                term = min(limits, key=limits.get)
                assert term == "0.5 x acceleration sqrt(h/|a|)" and 0.05 < limits[term] < 0.15
                caplog.clear()
            dt = factor * limits[term]
            run_scene(from_particles(in_tmp, x, v, m, effects=undamped, time={"t_end": 10.0, "dt": dt}))
        warnings = [r.getMessage() for r in caplog.records if "stability limit" in r.getMessage()]
        if factor > 1:
            assert len(warnings) == 1
            assert f"dt = {dt:g} exceeds the estimated stability limit {limits[term]:.3g} set by {term}" \
                in warnings[0]
        else:
            assert not warnings
        e = diagnostics(in_tmp / "out")["E_total"]
        energy_error[factor] = np.abs(e / e[0] - 1).max()
    assert energy_error[1.0] < 0.02 and energy_error[2.0] > 0.5


@pytest.mark.parametrize("integrator, omega_dt", [("leapfrog", 2.0), ("yoshida4", 1.5734)])
def test_reported_gravity_limit_is_where_the_orbit_turns_unstable(in_tmp, caplog, integrator, omega_dt):
    """x'' = -lambda x: the leapfrog is stable for sqrt(lambda) dt < 2, Yoshida's
    composition for < 1.5734 (the trace of its one-step map reaches -2 there). The
    reported limit is that value; 2 % below it the orbit stays bounded by the
    theory's amplitude, 2 % above it grows until the watchdog stops it."""
    with caplog.at_level(logging.WARNING, logger="toystar"), pytest.raises(NumericalError):
        run_scene(from_particles(in_tmp, [[0.5, 0, 0]], [[0, 0, 0]], [1.0],
                                 effects={"linear_gravity": {"lambda": "auto"}},
                                 time={"t_end": 1e5, "dt": 1.02 * omega_dt / sqrt(LAM),
                                       "integrator": integrator}))
    warning = next(r.getMessage() for r in caplog.records if "stability limit" in r.getMessage())
    assert f"limit {omega_dt / sqrt(LAM):.3g} set by gravity ({integrator}" in warning
    s = from_particles(in_tmp, [[0.5, 0, 0]], [[0, 0, 0]], [1.0],
                       effects={"linear_gravity": {"lambda": "auto"}},
                       time={"t_end": 2000 * 0.98 * omega_dt / sqrt(LAM), "dt": 0.98 * omega_dt / sqrt(LAM),
                             "integrator": integrator}, output={"snapshot_interval": 0.0})
    result = run_scene(s)
    r_outer = diagnostics(in_tmp / "out")["r_outer"]
    # leapfrog: the numerical orbit's x-amplitude is x0 / sqrt(1 - (omega dt / 2)^2) ~ 2.5 x0 here
    assert np.all(np.isfinite(result.state.x)) and r_outer.max() < 10 * 0.5


def test_explicit_euler_without_damping_is_reported_unstable_at_any_dt(in_tmp, caplog):
    """Explicit Euler multiplies an undamped oscillation by sqrt(1 + lambda dt^2) every
    step, so its stability limit is 0. With the drag solved exactly in the kick its
    one-step map has determinant e + lambda dt (1 - e)/nu (e = exp(-nu dt)), which
    stays <= 1 for dt <= nu/lambda: 0.497 for nu = 1."""
    for nu, expected in ((0.0, "limit 0 set by gravity (euler"),
                         (1.0, f"limit {1.0 / LAM:.3g} set by gravity (euler")):
        caplog.clear()
        with caplog.at_level(logging.WARNING, logger="toystar"):
            run_scene(from_particles(in_tmp, [[0.5, 0, 0]], [[0, 0, 0]], [1.0],
                                     effects={"linear_gravity": {"lambda": "auto"}, "damping": {"nu": nu}},
                                     time={"t_end": 1.0, "dt": 0.6, "integrator": "euler"}))
        assert any(expected in r.getMessage() for r in caplog.records), [r.getMessage() for r in caplog.records]


@pytest.mark.parametrize("integrator, dt, tolerance", [
    ("leapfrog", 0.01, 1e-5), ("leapfrog", 0.1, 1e-4), ("euler", 0.01, 1e-4), ("euler", 0.1, 1e-3)])
def test_stiff_damping_follows_the_overdamped_solution(in_tmp, caplog, integrator, dt, tolerance):
    """nu = 1e3, nu dt = 10 and 100: the drag is integrated exactly, so the run is stable
    and creeps toward the origin as the exact solution does, x ~ x0 exp(-lambda t / nu)."""
    with caplog.at_level(logging.WARNING, logger="toystar"):
        result = run_scene(from_particles(in_tmp, [[0.5, 0, 0]], [[0, 0, 0]], [1.0],
                                          effects={"linear_gravity": {"lambda": "auto"}, "damping": {"nu": 1e3}},
                                          time={"t_end": 20.0, "dt": dt, "integrator": integrator}))
    assert not [r for r in caplog.records if "stability limit" in r.getMessage()]
    exact = damped_oscillator(0.5, 20.0, LAM, 1e3)
    assert exact == pytest.approx(0.5 * math.exp(-LAM * 20 / 1e3), rel=1e-5)
    assert result.state.x[0, 0] == pytest.approx(exact, rel=tolerance)


@pytest.mark.parametrize("dt", [0.1, 1.0])
def test_stiff_damping_with_yoshida4_stays_bounded(in_tmp, dt):
    """Yoshida's middle substep runs backwards in time, where a drag would amplify by
    exp(1.7 nu dt/2) (measured before the fix: NaN by step 21 at nu dt = 100, an
    OverflowError at nu dt = 1000); the drag is applied around the composition instead,
    so it stays stable and the particle only ever approaches the origin."""
    result = run_scene(from_particles(in_tmp, [[0.5, 0, 0]], [[0, 0, 0]], [1.0],
                                      effects={"linear_gravity": {"lambda": "auto"}, "damping": {"nu": 1e3}},
                                      time={"t_end": 20.0, "dt": dt, "integrator": "yoshida4"}))
    r = diagnostics(in_tmp / "out")["r_outer"]
    assert np.all(np.isfinite(r)) and np.all(np.diff(r) <= 0) and 0 < result.state.x[0, 0] < 0.5


def test_stiff_damping_star_creeps_at_the_terminal_velocity(in_tmp):
    """The star with nu = 1e3 (nu dt = 10): every particle creeps at its terminal velocity
    a/nu, so in t = 2 none moves further than about t max|a| / nu (max|a| ~ 7 at the start)."""
    x, v, m = sample_ball(300, 0.75, 2.0, seed=3)
    result = run_scene(from_particles(in_tmp, x, v, m, time={"t_end": 2.0},
                                      effects={**TABLE_1_EFFECTS, "damping": {"nu": 1e3}}))
    a0 = load_snapshot(in_tmp / "out" / "snapshot_0000.hdf5")["Acceleration"]
    moved = np.linalg.norm(result.state.x - x, axis=1)
    assert np.all(np.isfinite(result.state.x))
    creep = 2.0 * np.linalg.norm(a0, axis=1).max() / 1e3
    assert 0.3 * creep < moved.max() < 1.2 * creep


# -- degenerate particle sets --------------------------------------------------------------

def test_coincident_particles_stay_finite_and_together(in_tmp):
    """Pairs at r = 0: the kernel gradient is 0 there, the two see identical forces, so
    they move as one for ever; everything stays finite."""
    x, v, m = sample_ball(300, 0.75, 2.0, seed=7)
    x[1], x[3], x[5] = x[0], x[2], x[0]  # a pair and a triple
    result = run_scene(from_particles(in_tmp, x, v, m, time={"t_end": 2.0}))
    s = result.state
    assert np.all(np.isfinite(s.x)) and np.all(np.isfinite(s.v)) and np.all(s.fields["density"] > 0)
    assert np.array_equal(s.x[0], s.x[1]) and np.array_equal(s.x[0], s.x[5])
    assert np.array_equal(s.x[2], s.x[3])


def test_isolated_particle_has_its_own_kernel_mass(in_tmp):
    x, v, m = sample_ball(200, 0.75, 2.0, seed=8)
    x[0] = [5.0, 0.0, 0.0]
    m[0] = 0.37
    result = run_scene(from_particles(in_tmp, x, v, m, time={"t_end": 0.5}))
    assert result.state.fields["density"][0] == pytest.approx(0.37 * W0_CUBIC, rel=1e-14)
    assert np.all(result.state.fields["density"][1:] > 0)


def test_particle_at_a_million_does_not_grow_the_neighbour_structure(in_tmp):
    """A particle at |x| = 1e6: it keeps its own kernel mass m W(0) and the memory of the
    run does not grow with the bounding box (a grid over the box would need ~1e22 cells).
    Measured in a fresh process: the peak resident memory of the same run with the star
    compact and with one particle at 1e6."""
    code = textwrap.dedent("""
        import resource, sys
        import numpy as np
        sys.path.insert(0, "tests")
        from scenes import scene
        from toystar.simulation.driver import run_scene
        from toystar.io.particles import write_particles
        from toystar.physics.polytrope import sample_ball

        def run(far, name):
            x, v, m = sample_ball(2000, 0.75, 2.0, seed=5)
            if far:
                x[17] = [1e6, -1e6, 1e6]
            write_particles(name + ".dat", x, v, m)
            s = scene(initial={"file": name + ".dat", "N": None, "seed": None}, time={"t_end": 0.2},
                      output={"dir": name, "snapshot_interval": 0.0},
                      effects={"pressure": {"h": 0.2}, "damping": {"nu": 0.1}})
            return run_scene(s).state

        run(False, "compact")
        before = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
        state = run(True, "far")
        after = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
        print(after - before, state.fields["density"][17] / state.m[17], state.x[17].tolist())
    """)
    done = subprocess.run([sys.executable, "-c", code.replace("tests", str(TESTS))], cwd=in_tmp,
                          capture_output=True, text=True, timeout=300, check=False)
    assert done.returncode == 0, done.stderr
    grown_kib, rho_over_m, x_far = done.stdout.split(maxsplit=2)
    assert int(grown_kib) < 20_000  # KiB: the far particle costs no more than noise
    assert float(rho_over_m) == pytest.approx(W0_CUBIC, rel=1e-14)
    assert x_far.strip() == "[1000000.0, -1000000.0, 1000000.0]"


def test_all_particles_at_one_point_move_as_one_damped_oscillator(in_tmp):
    """50 particles at one point: density M W(0) each, no pressure force between them
    (r = 0), so the clump follows x'' = -lambda x - nu x' exactly as one particle."""
    n = 50
    result = run_scene(from_particles(in_tmp, np.tile([0.3, 0.0, 0.0], (n, 1)), np.zeros((n, 3)),
                                      np.full(n, 2.0 / n), time={"t_end": 3.0}))
    s = result.state
    assert np.all(np.ptp(s.x, axis=0) == 0.0)
    assert s.fields["density"] == pytest.approx(np.full(n, 2.0 * W0_CUBIC), rel=1e-13)
    assert s.x[0, 0] == pytest.approx(damped_oscillator(0.3, 3.0, LAM, 0.1), abs=1e-4 * 0.3)


def test_single_particle(in_tmp):
    result = run_scene(from_particles(in_tmp, [[0.5, 0, 0]], [[0, 0, 0]], [2.0], time={"t_end": 3.0}))
    assert result.state.fields["density"][0] == pytest.approx(2.0 * W0_CUBIC, rel=1e-14)
    assert result.state.x[0, 0] == pytest.approx(damped_oscillator(0.5, 3.0, LAM, 0.1), abs=1e-4 * 0.5)


def test_two_particles_collide_symmetrically_and_conserve_energy(in_tmp):
    """Two equal particles 0.1 apart, undamped: their pressure throws them apart, gravity
    brings them back through each other again and again. The motion stays exactly
    mirror-symmetric, momentum exactly 0, and the energy (kinetic + internal + potential,
    80 here) is kept to 1e-3 with dt = 0.001."""
    result = run_scene(from_particles(in_tmp, [[0.05, 0, 0], [-0.05, 0, 0]], np.zeros((2, 3)), [1.0, 1.0],
                                      effects={"pressure": {"h": 0.2}, "linear_gravity": {"lambda": "auto"}},
                                      time={"t_end": 5.0, "dt": 0.001}))
    s = result.state
    assert np.array_equal(s.x[0], -s.x[1]) and np.array_equal(s.v[0], -s.v[1])
    assert result.summary["momentum"] == [0.0, 0.0, 0.0]
    d = diagnostics(in_tmp / "out")
    assert np.abs(d["r_outer"]).max() > 1.0  # they did fly apart
    assert np.max(np.abs(d["E_total"] / d["E_total"][0] - 1)) < 1e-3


# -- extreme parameters ----------------------------------------------------------------------

@pytest.mark.parametrize("k", [15, -15])
def test_very_large_and_very_small_K_are_the_same_star_on_another_clock(in_tmp, k):
    """The equations are invariant under K -> s^2 K (lambda -> s^2 lambda, as its formula
    is linear in K), nu -> s nu, t -> t / s, v -> s v. With s = 2^k every one of those
    rescalings is exact in floating point, so the run with K = 0.1 * 4^15 (1e8) or
    0.1 * 4^-15 (1e-10) and dt = "auto" must give the K = 0.1 positions bit for bit:
    the step control, the EOS and the forces neither overflow nor lose precision."""
    x, v, m = sample_ball(300, 0.75, 2.0, seed=11)
    s = 2.0 ** k

    def run(scale, name):
        sc = from_particles(in_tmp, x, v, m, star={"K": 0.1 * scale * scale},
                            time={"t_end": 2.0 / scale, "dt": "auto"},
                            output={"dir": str(in_tmp / name), "snapshot_interval": 0.5 / scale},
                            effects={**TABLE_1_EFFECTS, "damping": {"nu": 0.1 * scale}})
        return run_scene(sc).state

    reference, scaled = run(1.0, "reference"), run(s, "scaled")
    assert reference.step == scaled.step > 10
    assert np.array_equal(reference.x, scaled.x)
    assert np.array_equal(reference.v * s, scaled.v)


def test_very_large_K_with_the_table_dt_is_reported(in_tmp, caplog):
    """K = 1e4 makes the sound crossing h/c ~ 100 times shorter than for the table's K."""
    with caplog.at_level(logging.WARNING, logger="toystar"):
        run_scene(scene(initial={"N": 200}, star={"K": 1e4}, time={"t_end": 0.01},
                        output={"dir": str(in_tmp / "out"), "snapshot_interval": 0.0}))
    assert any("exceeds the estimated stability limit" in r.getMessage() for r in caplog.records)


@pytest.mark.parametrize("n, rms_bound, central_tolerance", [(0.5, 0.02, 0.05), (3.0, 0.06, 0.15)])
def test_polytropes_n_half_and_three_relax_and_balance_energy(in_tmp, n, rms_bound, central_tolerance):
    """n = 0.5 (stiff) and n = 3 (centrally concentrated) with nu = 1: the star settles
    onto its own analytic profile (measured: interior rms 0.5 % and 4.0 %, central
    density 2 % and 9 % low, the n = 3 peak smoothed by h = 0.3), and the energy obeys
    dE/dt = -nu sum m v^2: E(t) + integral of 2 nu E_kin dt = E(0) (measured: to 3e-4)."""
    result = run_scene(scene(initial={"N": 300}, star={"n": n}, time={"t_end": 20.0},
                             output={"dir": str(in_tmp / "out"), "snapshot_interval": 0.0},
                             effects={"pressure": {"h": 0.3}, "linear_gravity": {"lambda": "auto"},
                                      "damping": {"nu": 1.0}}))
    assert result.summary["density_rms_error"] < rms_bound
    rho_c = float(analytic_density(0.0, 2.0, 0.75, 0.1, n))
    assert result.summary["central_density"] == pytest.approx(rho_c, rel=central_tolerance)
    d = diagnostics(in_tmp / "out")
    dissipated = np.concatenate([[0.0], np.cumsum(np.diff(d["t"]) * (d["E_kinetic"][1:] + d["E_kinetic"][:-1]))])
    assert np.max(np.abs(d["E_total"] + 1.0 * dissipated - d["E_total"][0])) < 2e-3 * d["E_total"][0]


@pytest.mark.slow
def test_long_undamped_run_has_bounded_energy_error_without_drift(in_tmp):
    """t = 200 (about 64 gravity periods) undamped with the leapfrog: the energy error
    oscillates but does not grow (measured: max 1.9e-4, the same in the first and the
    last quarter). A non-symplectic integrator drifts here: explicit Euler ends with
    4500 times the initial energy. The trajectory is chaotic, so the fitted slope is a
    random number of round-off: over 18 runs from initial positions scaled by
    1 +- 1e-15 ... 8e-15, with the code before and after the core redesign, it moved the
    error by 0.003-0.22 of its maximum (no sign preferred), so the bound is 0.3."""
    result = run_scene(scene(initial={"N": 200}, time={"t_end": 200.0, "dt": 0.02},
                             output={"dir": str(in_tmp / "out"), "snapshot_interval": 0.0},
                             effects={"pressure": {"h": 0.3}, "linear_gravity": {"lambda": "auto"}}))
    assert result.summary["steps"] == 10000
    d = diagnostics(in_tmp / "out")
    error = d["E_total"] / d["E_total"][0] - 1.0
    quarter = len(error) // 4
    first, last = np.abs(error[:quarter]).max(), np.abs(error[-quarter:]).max()
    slope = np.polyfit(d["t"], error, 1)[0]
    assert np.abs(error).max() < 1e-3
    assert last < 1.5 * first
    assert abs(slope) * 200.0 < 0.3 * np.abs(error).max()


def nearest_neighbour_distances(x):
    d2 = np.sum((x[:, None, :] - x[None, :, :]) ** 2, axis=-1)
    np.fill_diagonal(d2, np.inf)
    return np.sqrt(d2.min(axis=1))


@pytest.mark.slow
def test_pairing_instability_of_the_cubic_spline_and_not_of_wendland_c2(in_tmp):
    """h = 0.4 at N = 1000: ~300 neighbours each. The cubic B-spline's force goes to 0
    at r -> 0 and the particles clump in pairs (Dehnen & Aly 2012): after relaxing to
    t = 10 (nu = 1) the median nearest-neighbour distance is a third of the mean spacing
    (N / volume)^(-1/3) and a third of the particles have a partner closer than 0.2 of it
    (a random set: 3 %). Wendland C2 relaxes into an even glass instead (measured:
    median 0.92, none closer than 0.66 of the mean spacing)."""
    measured = {}
    for kernel in ("cubic_spline", "wendland_c2"):
        result = run_scene(scene(time={"t_end": 10.0, "dt": 0.04},
                                 output={"dir": str(in_tmp / kernel), "snapshot_interval": 0.0},
                                 effects={"pressure": {"h": 0.4, "kernel": kernel},
                                          "linear_gravity": {"lambda": "auto"}, "damping": {"nu": 1.0}}))
        spacing = (4.0 / 3.0 * pi * result.summary["outer_radius"] ** 3 / 1000) ** (1.0 / 3.0)
        nn = nearest_neighbour_distances(result.state.x) / spacing
        measured[kernel] = (np.median(nn), np.mean(nn < 0.2), nn.min())
    median, paired, closest = measured["cubic_spline"]
    assert median < 0.45 and paired > 0.15 and closest < 0.05
    median, paired, closest = measured["wendland_c2"]
    assert median > 0.8 and paired == 0.0 and closest > 0.4


# -- the watchdog ---------------------------------------------------------------------------

def leapfrog_blow_up_step(x0, lam, dt):
    """The step at which the leapfrog on x'' = -lam x first holds a NaN/Inf or an x or v
    whose square overflows (its energy would: the watchdog's check), and the state one
    step before (replaying the integrator's arithmetic)."""
    x, v, a = np.float64(x0), np.float64(0.0), np.float64(-lam * x0)
    with np.errstate(all="ignore"):
        for step in range(1, 10000):
            previous = x
            v = v + 0.5 * dt * a
            x = x + dt * v
            a = 0.0 - lam * x
            v = v + 0.5 * dt * a
            if not (np.isfinite(x * x) and np.isfinite(v * v) and np.isfinite(a)):
                return step, previous
    raise AssertionError("no blow-up")


def test_watchdog_stops_a_real_blow_up_with_step_time_particle_and_last_good_state(in_tmp, capsys, caplog):
    """Gravity only, dt = 1.5 x the leapfrog's limit 2/sqrt(lambda): every orbit grows by
    ~x6.9 a step until it overflows; the outermost particle (id 2) goes first. The CLI
    warns before the run, then stops with exit code 3 naming step, time and particle,
    and last_good.hdf5 holds the finite state one step before."""
    dt = 1.5 * 2.0 / sqrt(LAM)
    s = from_particles(in_tmp, [[0.001, 0, 0], [0.5, 0, 0], [0, 0.003, 0]], np.zeros((3, 3)), [1.0, 1.0, 1.0],
                       effects={"linear_gravity": {"lambda": "auto"}}, time={"t_end": 1e6, "dt": dt})
    (in_tmp / "s.toml").write_text(dump_toml(s))
    capsys.readouterr()
    with caplog.at_level(logging.WARNING, logger="toystar"):
        assert main(["run", "s.toml"]) == 3
    err = capsys.readouterr().err.strip().splitlines()
    step, previous = leapfrog_blow_up_step(0.5, LAM, dt)
    assert any("exceeds the estimated stability limit 1.41 set by gravity" in r.getMessage()
               for r in caplog.records)
    assert "Traceback" not in "\n".join(err)
    assert err[-1].startswith("toystar: error: overflowing value (x^2 or v^2 past the float range")
    assert f"at step {step}, t = {step * dt:.6g}, particle id 2 " in err[-1]
    good = load_snapshot(in_tmp / "out" / "last_good.hdf5")
    assert good.step == step - 1 and good.time == pytest.approx((step - 1) * dt)
    assert np.all(np.isfinite(good["Coordinates"]))
    assert good["Coordinates"][1, 0] == pytest.approx(previous, rel=1e-12)
    assert not (in_tmp / "out" / "final.hdf5").exists()
    with h5py.File(in_tmp / "out" / "last_good.hdf5") as f:
        assert f["PartType0/Coordinates"].shape == (3, 3)


class Poison(Effect):
    """Test-only effect: particle 7's acceleration turns NaN in the 26th force pass
    (the initial one, then one a leapfrog step: the pass of step 25)."""

    name = "poison"

    def __init__(self, values, star):
        super().__init__(values, star)
        self.passes = 0

    def accelerate(self, state, a):
        self.passes += 1
        if self.passes == 26:
            a[7, 1] = np.nan


def test_watchdog_names_the_particle_that_went_bad(in_tmp, monkeypatch):
    monkeypatch.setitem(effects.REGISTRY, "poison", Poison)
    s = scene(initial={"N": 100}, time={"t_end": 1.0, "dt": 0.01},
              output={"dir": str(in_tmp / "out"), "snapshot_interval": 0.1},
              effects={**TABLE_1_EFFECTS, "poison": {}})
    with pytest.raises(NumericalError) as failure:
        run_scene(s)
    message = str(failure.value)
    assert "at step 25, t = 0.25, particle id 8 " in message
    good = load_snapshot(in_tmp / "out" / "last_good.hdf5")
    assert good.step == 24 and np.all(np.isfinite(good["Acceleration"]))
    assert np.all(np.isfinite(good["Density"]))
    assert (in_tmp / "out" / "snapshot_0002.hdf5").exists() and not (in_tmp / "out" / "snapshot_0003.hdf5").exists()
    rows = diagnostics(in_tmp / "out")
    assert rows["step"][-1] == 25  # the record ends with the bad step


def test_watchdog_stops_an_energy_that_overflows_while_positions_stay_finite(in_tmp, capsys):
    """Explicit Euler at dt = 1 on a = -x grows every orbit by sqrt(2) a step: from
    v = 1e150 the kinetic energy m v^2/2 (v^2 doubling a step) overflows at step 28 while
    x, v and a are still finite (they would overflow only at step ~1050). The watchdog
    stops the run there, in that step (the kick checks v^2), exit code 3, naming the
    particle, with the state one step before kept; without it the run 'finished' with
    E = inf in its summary."""
    s = from_particles(in_tmp, [[0.0, 0, 0]], np.array([[1e150, 0, 0]]), [1.0],
                       effects={"linear_gravity": {"lambda": 1.0}},
                       time={"t_end": 200.0, "dt": 1.0, "integrator": "euler"},
                       output={"diagnostics_every": 1})
    (in_tmp / "s.toml").write_text(dump_toml(s))
    capsys.readouterr()
    assert main(["run", "s.toml"]) == 3
    err = capsys.readouterr().err.strip().splitlines()
    assert "Traceback" not in "\n".join(err)
    # the kick's check catches the square of v past the float range in the step itself
    assert err[-1].startswith("toystar: error: overflowing value (x^2 or v^2 past the float range, so its "
                              "energy) at step ")
    assert "particle id 1" in err[-1]
    step = int(err[-1].split("at step ")[1].split(",")[0])
    assert step == 28
    good = load_snapshot(in_tmp / "out" / "last_good.hdf5")
    assert good.step == step - 1 and 0.5 * np.sum(good["Velocities"] ** 2) < np.inf
    assert not (in_tmp / "out" / "final.hdf5").exists()


def test_a_time_step_collapsed_from_the_start_is_refused_up_front(in_tmp, capsys):
    """dt = "auto" with one particle at |v| = 1e100 among a star at rest: the sound
    crossing h/(c+|v|) gives dt ~ 1e-101, which could never reach t_end. The first step's
    estimate says so before anything is written: exit 2, the estimate and the time scale
    that set it, no output folder. (A dt that collapses later, during the run, is the
    watchdog's: tests/test_faults.py::test_a_dt_auto_that_collapses_during_the_run_stops_with_exit_3.)"""
    x, v, m = sample_ball(50, 0.75, 2.0, 3)
    v[7, 0] = 1e100
    s = from_particles(in_tmp, x, v, m, effects={"pressure": {"h": 0.3}},
                       time={"t_end": 1.0, "dt": "auto"})
    (in_tmp / "s.toml").write_text(dump_toml(s))
    capsys.readouterr()
    assert main(["run", "s.toml"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "Traceback" not in err[0]
    assert err[0].startswith('toystar: error: s.toml: [time] t_end = 1 with dt = "auto" means about ')
    assert "sound crossing h/(c+|v|)" in err[0] and "more than 1e+09 are refused" in err[0]
    assert not (in_tmp / "out").exists()


def test_an_initial_energy_that_overflows_is_refused_before_any_output(in_tmp, capsys):
    s = from_particles(in_tmp, [[0.0, 0, 0], [1.0, 0, 0]], np.array([[1e160, 0, 0], [0, 0, 0]]), [1.0, 1.0],
                       effects={"damping": {"nu": 0.1}}, time={"t_end": 1.0})
    (in_tmp / "s.toml").write_text(dump_toml(s))
    capsys.readouterr()
    assert main(["run", "s.toml"]) == 3
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "the initial state's kinetic energy is inf" in err[0]
    assert not (in_tmp / "out").exists()
