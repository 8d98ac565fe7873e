"""The artificial viscosity (Monaghan 1997): its pair term against a direct sum of the
formula, what it conserves and dissipates, its energy budget, what it is for (the fast
head-on collision: no interpenetration), what a scene without it pays (nothing), and
its options' validation."""

import json
import os
import subprocess
import sys
import tomllib
from math import pi, sqrt
from pathlib import Path

import numpy as np
import pytest
from test_bad_input import GOOD_PARTICLE, fails_cleanly, scene_text

from toystar.cli import main
from toystar.compile.pair_passes import empty_particles, pair_pass
from toystar.io.snapshots import load_snapshot
from toystar.neighbours.velocities import gather_velocities
from toystar.neighbours.verlet import VerletList
from toystar.physics import KERNELS
from toystar.physics.kernels import kernel_gradient
from toystar.physics.polytrope import sample_ball
from toystar.physics.sph import DENSITY, PRESSURE_FORCE, VISCOSITY
from toystar.simulation.driver import run_scene
from toystar.simulation.scene import builtin_scenes

K, GAMMA = 0.1, 2.0


def sorted_particles(x, v, m, h, alpha, beta):
    """The particles in a Verlet list's cell order after the density pass, velocities
    gathered: what the pressure effect hands the force pass."""
    nl = VerletList(0.25)
    nl.update(x, h, m)
    P = empty_particles((DENSITY, PRESSURE_FORCE, VISCOSITY), len(m), {
        "kernel": KERNELS["cubic_spline"], "K": K, "gamma": GAMMA, "alpha": alpha, "beta": beta})
    P = P._replace(x=nl.X, y=nl.Y, z=nl.Z, m=nl.m, inv_h=nl.inv_h)
    pair_pass((DENSITY,), P)(P, nl)
    gather_velocities(nl.perm, v, P.vx, P.vy, P.vz, P.avx, P.avy, P.avz)
    return nl, P


def viscous_accelerations(x, v, m, h, alpha=1.0, beta=2.0):
    """(a_visc from the fused pass minus the pressure-only pass, a_visc the term booked
    apart, rho, c), all in the particles' own order."""
    nl, P = sorted_particles(x, v, m, h, alpha, beta)
    pair_pass((PRESSURE_FORCE, VISCOSITY), P)(P, nl)
    fused = np.stack([P.ax, P.ay, P.az], axis=1)
    booked = np.stack([P.avx, P.avy, P.avz], axis=1)
    pair_pass((PRESSURE_FORCE,), P)(P, nl)
    pressure = np.stack([P.ax, P.ay, P.az], axis=1)
    order = np.argsort(nl.perm)
    return (fused - pressure)[order], booked[order], P.rho[order], P.c[order]


def reference_viscosity(x, v, m, h, rho, c, alpha, beta):
    """docs/physics.md §13's formula summed over all pairs, in plain Python."""
    a = np.zeros_like(x)
    kernel = KERNELS["cubic_spline"]
    for i in range(len(m)):
        for j in range(len(m)):
            dx, dv = x[i] - x[j], v[i] - v[j]
            r = sqrt(dx @ dx)
            if j == i or r >= max(h[i], h[j]) or dv @ dx >= 0.0:
                continue
            w = dv @ dx / r
            v_sig = c[i] + c[j] - beta * w
            pi_ij = -0.5 * alpha * v_sig * w / (0.5 * (rho[i] + rho[j]))
            a[i] -= m[j] * pi_ij * kernel_gradient(r, 0.5 * (1 / h[i] + 1 / h[j]), kernel) * dx / r
    return a


@pytest.fixture(scope="module")
def gas():
    """400 particles of a star with unequal support radii and random velocities."""
    rng = np.random.default_rng(7)
    x, _, m = sample_ball(400, 0.75, 2.0, 3)
    v = rng.normal(0.0, 0.5, x.shape)
    h = rng.uniform(0.18, 0.26, len(m))
    return x, v, m, h


def test_the_term_is_the_formula_and_is_booked_apart(gas):
    """The fused pass adds exactly the Monaghan term of the all-pairs formula (H_ij the
    pressure term's mean), and books the same acceleration apart for the energy."""
    x, v, m, h = gas
    alpha, beta = 0.7, 1.6
    added, booked, rho, c = viscous_accelerations(x, v, m, h, alpha, beta)
    ref = reference_viscosity(x, v, m, h, rho, c, alpha, beta)
    scale = np.max(np.abs(ref))
    assert scale > 0.1
    assert np.max(np.abs(added - ref)) < 1e-11 * scale
    assert np.max(np.abs(booked - ref)) < 1e-12 * scale


def test_the_pair_forces_conserve_momentum_and_only_dissipate(gas):
    """Pi_ij symmetric, grad W_ij antisymmetric: sum m a_visc = 0 to round-off. The
    power sum m v . a_visc is negative (it takes kinetic energy), and it scales as
    alpha; receding pairs (a homologous expansion v = x) feel nothing at all."""
    x, v, m, h = gas
    _, a1, _, _ = viscous_accelerations(x, v, m, h, alpha=1.0)
    _, a2, _, _ = viscous_accelerations(x, v, m, h, alpha=2.0)
    total = m @ np.abs(a1)
    assert np.all(np.abs(m @ a1) < 1e-14 * total)
    power = np.sum(m[:, None] * v * a1)
    assert power < -0.01 * np.sum(m[:, None] * np.abs(v * a1))
    assert np.sum(m[:, None] * v * a2) == pytest.approx(2.0 * power, rel=1e-12)
    _, expanding, _, _ = viscous_accelerations(x, x.copy(), m, h)
    assert np.all(expanding == 0.0)
    _, contracting, _, _ = viscous_accelerations(x, -x, m, h)
    assert np.sum(m[:, None] * -x * contracting) < 0.0


# -- the fast head-on collision -------------------------------------------------------

def fast_collision(tmp_path, viscous, t_end=1.2):
    """The built-in collision-fast scene to t_end, with or without its viscosity:
    (diagnostics columns, snapshots, the ids of star A)."""
    scene = tomllib.loads(builtin_scenes()["collision-fast"].read_text())
    scene["time"]["t_end"] = t_end
    scene["output"].update(plot=False, dir=str(tmp_path / ("viscous" if viscous else "inviscid")))
    if not viscous:
        del scene["effects"]["viscosity"]
    result = run_scene(scene)
    d = np.genfromtxt(result.outdir / "diagnostics.csv", delimiter=",", names=True)
    snaps = [load_snapshot(p) for p in sorted(result.outdir.glob("snapshot_*.hdf5"))]
    return d, snaps, scene["initial"]["bodies"][0]["N"]


def interpenetration(snap, n_a, depth):
    """The fraction of each star's particles found more than `depth` beyond the contact
    plane x = 0 (the centre of mass) on the other star's side, averaged over the two."""
    x, ids = snap["Coordinates"][:, 0], snap["ParticleIDs"]
    a = ids <= n_a
    return 0.5 * (np.mean(x[a] > depth) + np.mean(x[~a] < -depth))


@pytest.fixture(scope="module")
def collisions(tmp_path_factory):
    root = tmp_path_factory.mktemp("collision-fast")
    return {viscous: fast_collision(root, viscous) for viscous in (True, False)}


def test_fast_collision_is_at_twice_the_sound_speed():
    """Each body M = 1, R = 0.6 (n = 1): rho(0) = 15 M / (8 pi R^3), c(0) = sqrt(gamma K
    rho(0)); they start at a relative speed of at least 2 c(0)."""
    scene = tomllib.loads(builtin_scenes()["collision-fast"].read_text())
    a, b = scene["initial"]["bodies"]
    rho0 = 15 * a["M"] / (8 * pi * a["R"] ** 3)
    c0 = sqrt(GAMMA * scene["star"]["K"] * rho0)
    assert a["velocity"][0] - b["velocity"][0] >= 2.0 * c0
    assert b["offset"][0] - a["offset"][0] > a["R"] + b["R"]  # apart at the start
    assert "damping" not in scene["effects"]


@pytest.mark.slow
def test_without_viscosity_the_stars_pass_through_each_other(collisions):
    """At maximum compression (the largest density, t = 0.65), measured 22.6 % of the
    particles are more than h = 0.2 beyond the contact plane without viscosity and none
    with it, the scene's Cullen-Dehnen switch on (1.6 % more than h/2; 1.2 % with a
    constant alpha). Without it star A's centre of mass goes on through the plane to
    +0.58 by t = 1.2 (the stars pass through each other: 92 % beyond h), with it A's
    stays on its side (at most -0.064; 8.8 % beyond h at t = 1.2, the merged star's
    sloshing; -0.07 and 7 % with a constant alpha)."""
    found = {}
    for viscous, (_, snaps, n_a) in collisions.items():
        peak = max(snaps, key=lambda s: s["Density"].max())
        assert 0.5 < peak.time < 0.8
        found[viscous] = interpenetration(peak, n_a, 0.2)
        found[viscous, "com"] = max(float(np.mean(s["Coordinates"][s["ParticleIDs"] <= n_a, 0])) for s in snaps)
    assert found[True] < 0.005 and found[False] > 0.15
    assert found[True, "com"] < -0.05 and found[False, "com"] > 0.4


@pytest.mark.slow
def test_the_energy_viscosity_removes_closes_the_budget(collisions):
    """No damping: E_total + E_lost_viscous stays E(0) to the integrator's accuracy
    (measured with the scene's switch 2.2e-4 of E(0) to t = 1.2, 2.8e-4 to t = 3; 2.4e-4
    and 2.9e-4 with a constant alpha) while the viscosity takes 42 % of E(0) (43 %);
    momentum stays zero."""
    d, _, _ = collisions[True]
    e0 = d["E_total"][0]
    assert d["E_lost_viscous"][-1] > 0.3 * e0
    assert np.all(np.diff(d["E_lost_viscous"]) > -1e-12 * e0)
    assert np.max(np.abs(d["E_total"] + d["E_lost_viscous"] - e0)) < 1e-3 * e0
    assert np.all(np.abs([d["p_x"], d["p_y"], d["p_z"]]) < 1e-12)
    inviscid, _, _ = collisions[False]
    assert "E_lost_viscous" not in inviscid.dtype.names
    assert np.max(np.abs(inviscid["E_total"] - inviscid["E_total"][0])) < 1e-3 * e0


# -- cost and options ------------------------------------------------------------------

def test_a_scene_without_viscosity_pays_nothing(in_tmp):
    """The sheet's scene, a few steps: the viscosity's passes are never imported, no
    pass with its term is composed, and the sorted particles carry no velocities."""
    code = ("import sys, json\n"
            "from toystar.simulation.driver import run_scene\n"
            "from scenes import scene\n"
            "from toystar.compile.pair_passes import passes_made\n"
            "s = scene(time={'t_end': 0.05}, output={'dir': 'out'})\n"
            "result = run_scene(s)\n"
            "made = {' + '.join(p.names): p.compiled() for p in passes_made()}\n"
            "print(json.dumps({'passes': made, 'velocities': 'toystar.neighbours.velocities' in sys.modules\n"
            "                  or any('vx' in p.fields for p in passes_made())}))\n")
    root = Path(__file__).resolve().parents[1]
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True,
                          env={**os.environ, "PYTHONPATH": f"{root / 'tests'}{os.pathsep}{root}"})
    seen = json.loads(done.stdout.strip().splitlines()[-1])
    # the density and the force passes, each its row and its parallel loop
    assert seen == {"passes": {"density_term": 2, "pressure_term_equal_h": 2}, "velocities": False}


@pytest.fixture
def project(in_tmp):
    (in_tmp / "particles.dat").write_text(GOOD_PARTICLE * 3)
    return in_tmp


def test_the_good_viscous_scene_runs(project, capsys):
    (project / "s.toml").write_text(scene_text() + "[effects.viscosity]\nalpha = 0.5\n")
    assert main(["run", "s.toml", "-q"]) == 0
    summary = json.loads((project / "out" / "summary.json").read_text())
    assert summary["effects"][-1] == "viscosity" and summary["viscous_energy_lost"] >= 0.0
    params = load_snapshot(project / "out" / "final.hdf5").params
    assert params["resolved/effects/viscosity/alpha"] == 0.5 and params["resolved/effects/viscosity/beta"] == 2.0


@pytest.mark.parametrize("table, expected", [
    ("alpha = -1.0", "[effects.viscosity] alpha must be >= 0, got -1.0"),
    ('beta = "two"', "[effects.viscosity] beta must be a number, got 'two'"),
    ("alfa = 1.0", "[effects.viscosity] unknown key 'alfa' (did you mean 'alpha'?)"),
    ("beta = inf", "[effects.viscosity] beta must be a finite number"),
    ('switch = "cd"', "[effects.viscosity] switch must be one of 'none', 'balsara', 'cullen-dehnen', got 'cd'"),
    ("decay_length = 0.0", "[effects.viscosity] decay_length must be > 0, got 0.0"),
], ids=["out-of-range", "wrong-type", "unknown-key", "inf", "unknown-switch", "zero-decay"])
def test_bad_viscosity_option(project, capsys, table, expected):
    (project / "s.toml").write_text(scene_text() + f"[effects.viscosity]\n{table}\n")
    fails_cleanly(project, capsys, ["run", "s.toml"], "s.toml: ", expected)


def test_viscosity_needs_the_pressure_pass(project, capsys):
    text = scene_text().replace("[effects.pressure]\n", "") + "[effects.viscosity]\n"
    (project / "s.toml").write_text(text)
    fails_cleanly(project, capsys, ["run", "s.toml"], "s.toml: ", "[effects.viscosity] the viscosity",
                  "needs [effects.pressure]")
    (project / "s.toml").write_text(scene_text(pressure='neighbours = "all_pairs"') + "[effects.viscosity]\n")
    fails_cleanly(project, capsys, ["run", "s.toml"], "s.toml: ", "[effects.viscosity] needs [effects.pressure] "
                  'neighbours = "verlet"')
