"""[initial] distribution: particles on the analytic equilibrium (a random sample, a
stretch-mapped lattice), stretch, mk_ini's flags, and the bad values of each."""

import subprocess
import sys

import numpy as np
import pytest
from scenes import scene

import mk_ini
from toystar.analysis.diagnostics import density_error
from toystar.io.particles import read_particles
from toystar.io.snapshots import load_snapshot
from toystar.physics.polytrope import LaneEmdenProfile, ToyStarProfile, linear_gravity_constant, sample_ball
from toystar.physics.sampling import fcc_ball, lattice_profile, mass_fraction_table, sample_profile
from toystar.simulation.driver import run_scene
from toystar.simulation.initial import star_particles
from toystar.simulation.scene import load_scene

STAR = {"n": 1.0, "K": 0.1, "R": 0.75, "M": 2.0}
TOY = ToyStarProfile(STAR, linear_gravity_constant(2.0, 0.75, 0.1, 1.0))


def enclosed_fraction_gap(x, profile):
    """max over particles of |fraction of particles inside r_k - F(r_k/R)| (Kolmogorov's D)."""
    r = np.sort(np.linalg.norm(x, axis=1))
    s, F = mass_fraction_table(profile)
    model = np.interp(r / profile.radius, s, F)
    k = np.arange(1, len(r) + 1) / len(r)
    return max(np.max(np.abs(k - model)), np.max(np.abs(k - 1.0 / len(r) - model)))


def test_mass_fraction_of_the_n1_profile_is_exact():
    """For n = 1, F(s) = (5 s^3 - 3 s^5)/2 (int (1 - t^2) t^2 dt = s^3/3 - s^5/5, over 2/15)."""
    s, F = mass_fraction_table(TOY)
    assert np.max(np.abs(F - (5 * s ** 3 - 3 * s ** 5) / 2)) < 1e-9


@pytest.mark.parametrize("profile", [TOY, ToyStarProfile(dict(STAR, n=1.5), 1.0),
                                     LaneEmdenProfile(dict(STAR, K=0.358098621956), 1.0)],
                         ids=["toy n=1", "toy n=1.5", "lane-emden"])
def test_random_sample_follows_the_profile_with_the_mk_ini_draws(profile):
    """Kolmogorov-Smirnov: D < 1.63/sqrt(N) at the 1 % level for a true sample; the
    directions are the mk_ini ball's (same generator, same order), only radii move."""
    N = 20000
    x, v, m = sample_profile(N, profile, 2.0, seed=4)
    assert enclosed_fraction_gap(x, profile) < 1.63 / np.sqrt(N)
    assert np.linalg.norm(x, axis=1).max() <= profile.radius and np.all(v == 0) and m.sum() == pytest.approx(2.0)
    ball = sample_ball(N, profile.radius, 2.0, seed=4)[0]
    unit = lambda p: p / np.linalg.norm(p, axis=1)[:, None]  # noqa: E731
    assert np.allclose(unit(x), unit(ball), atol=1e-12)


def test_lattice_is_an_fcc_ball_mapped_onto_the_profile():
    """fcc: every point's 12 nearest neighbours at distance sqrt(2) (lattice constant 2).
    The stretch map moves each point to where the profile's mass fraction F equals the
    uniform lattice's volume fraction (r/r_N)^3 at its old radius; deterministic."""
    p, r = fcc_ball(1000)
    assert len(p) == 1000 and r[0] == 0.0 and np.all(np.diff(r) >= 0)
    d = np.linalg.norm(p[:200, None, :] - p[None, :, :], axis=2)
    assert np.all(np.sort(d, axis=1)[:, 1:13] == pytest.approx(np.sqrt(2.0)))
    s, F = mass_fraction_table(TOY)
    for N in (1000, 4000):
        x, v, m = lattice_profile(N, TOY, 2.0)
        assert len(m) == N and np.all(m == 2.0 / N) and np.all(v == 0)
        assert np.all(x[0] == 0.0) and np.linalg.norm(x, axis=1).max() < 0.75
        p, r = fcc_ball(N)
        assert np.allclose(np.cross(x, p), 0.0, atol=1e-12)  # moved along the radius only
        uniform = np.minimum((r / (3 * N / (2 * np.pi)) ** (1 / 3)) ** 3, 1 - 0.5 / N)
        assert np.max(np.abs(np.interp(np.linalg.norm(x, axis=1) / 0.75, s, F) - uniform)) < 1e-8
        assert np.linalg.norm(m @ x) / m.sum() < 4e-3  # the cut outer shell (2.6e-3 at N = 1000)
        assert np.array_equal(x, lattice_profile(N, TOY, 2.0)[0])


def initial_density_error(raw, outdir):
    """The interior density rms error (r < 0.8 R) of a scene's initial state, as the
    summary measures the final one."""
    run_scene(dict(raw, time=dict(raw["time"], t_end=raw["time"]["dt"])), outdir=outdir)
    s = load_snapshot(outdir + "/snapshot_0000.hdf5")
    return density_error(s["Coordinates"], s["Masses"], s["Density"], s.profile, 0.6)[0]


def test_lattice_starts_closer_to_the_analytic_star_than_the_relaxed_star(in_tmp):
    """Table 1 (N = 1000, h = 0.2): the production run ends with an interior rms error of
    3.8 % of rho(0) (README); the stretch-mapped lattice starts at 2.1 % (the kernel's
    smoothing of the curved profile, -1.5 % of rho(0) throughout the interior, is most
    of it), a random sample of the same profile at 33 %."""
    relaxed = run_scene(scene(output={"snapshot_interval": 0.0}), outdir="relaxed").summary["density_rms_error"]
    lattice = initial_density_error(scene(initial={"distribution": "lattice"}), "lattice")
    random = initial_density_error(scene(initial={"distribution": "profile"}), "profile")
    assert lattice < 0.025 < 0.035 < relaxed < 0.045
    assert random > 5 * relaxed


def test_the_lane_emden_scene_starts_on_rho_c_sin_xi_over_xi(in_tmp):
    """The lane-emden scene's lattice is mapped onto the profile its self-gravity holds:
    at each lattice shell the particles inside (half the shell counted) are the n = 1
    Lane-Emden star's mass fraction (sin(pi s) - pi s cos(pi s))/pi, s = r/R, to the
    shell counts' grain (measured rms 0.39 %, max 1.2 %; the toy star's (5 s^3 - 3 s^5)/2
    is 4.4 % rms off), and its SPH density at t = 0 is rho_c sin(xi)/xi to the
    kernel's smoothing (interior rms 1.5 % of rho_c; the uniform ball the scene
    started from before was 70 % off)."""
    raw = load_scene("lane-emden").raw
    x, _, m = star_particles(load_scene("lane-emden"))
    r = np.linalg.norm(x, axis=1)
    shells, counts = np.unique(np.round(r, 12), return_counts=True)
    inside = (np.cumsum(counts) - 0.5 * counts) / len(m)
    s = shells / raw["star"]["R"]
    gap = inside - (np.sin(np.pi * s) - np.pi * s * np.cos(np.pi * s)) / np.pi
    assert np.sqrt(np.mean(gap ** 2)) < 0.006 and np.max(np.abs(gap)) < 0.02
    assert np.linalg.norm(m @ x) / m.sum() < 1e-3 and np.max(r) < raw["star"]["R"]
    start = initial_density_error(dict(raw, output=dict(raw["output"], plot=False)), "start")
    assert start < 0.02


def test_stretch_scales_every_position_and_a_missing_file_is_created_so(in_tmp):
    raw = scene(initial={"file": "eq.dat", "distribution": "lattice", "stretch": 1.15},
                time={"t_end": 0.01}, output={"snapshot_interval": 0.0})
    run_scene(raw, outdir="out")
    x = read_particles(in_tmp / "eq.dat")[0]
    assert np.allclose(x, 1.15 * lattice_profile(1000, TOY, 2.0)[0], rtol=0, atol=1e-15)


def test_mk_ini_writes_the_same_distributions(in_tmp, capsys):
    assert mk_ini.main(["--distribution", "lattice", "--stretch", "1.15", "-o", "l.dat"]) == 0
    assert "lattice" in capsys.readouterr().out
    assert np.allclose(read_particles(in_tmp / "l.dat")[0], 1.15 * lattice_profile(1000, TOY, 2.0)[0],
                       rtol=0, atol=1e-15)
    assert mk_ini.main(["--distribution", "profile", "-N", "300", "--seed", "3", "-o", "p.dat"]) == 0
    assert np.allclose(read_particles(in_tmp / "p.dat")[0], sample_profile(300, TOY, 2.0, 3)[0], rtol=0, atol=1e-15)
    assert mk_ini.main(["--stretch", "0", "-o", "z.dat"]) == 2
    assert "--stretch must be > 0" in capsys.readouterr().err


@pytest.mark.parametrize("initial, message", [
    ('distribution = "latice"', "[initial] distribution must be one of 'ball', 'profile', 'lattice', got 'latice'"),
    ("stretch = 0", "[initial] stretch must be > 0, got 0.0"),
    ('stretch = "big"', "[initial] stretch must be a number, got 'big'"),
    ("stretch = 1.1\n[[initial.bodies]]\nN = 10\nR = 0.5\nM = 1.0",
     "[initial] stretch applies to the [star]'s particles, not to [[initial.bodies]]"),
    ('distribution = "lattice"\n[[initial.bodies]]\nN = 10\nR = 0.5\nM = 1.0',
     "[initial] distribution applies to the [star]'s particles"),
])
def test_bad_initial_values_are_one_line_errors(in_tmp, initial, message):
    (in_tmp / "bad.toml").write_text(f"[initial]\n{initial}\n[effects.pressure]\n")
    done = subprocess.run([sys.executable, "-m", "toystar", "run", "bad.toml"], capture_output=True, text=True)
    assert done.returncode == 2 and done.stderr.count("\n") == 1 and "Traceback" not in done.stderr
    assert "bad.toml" in done.stderr and message in done.stderr, done.stderr
    assert not (in_tmp / "output").exists()
