"""Whole runs: a gravity-only orbit, the production run's density profile, the CLI."""

import json
import subprocess
import sys
from math import sqrt

import h5py
import numpy as np
import pytest
from scenes import ROOT_PARAMS, scene

from toystar.io.particles import read_particles
from toystar.io.snapshots import load_snapshot
from toystar.physics.polytrope import linear_gravity_constant
from toystar.simulation.driver import run_scene


def test_gravity_only_particle_follows_the_cosine(in_tmp):
    """x'' = -lambda x from rest at x0: x(t) = x0 cos(sqrt(lambda) t). Leapfrog with
    dt = 0.01 has a phase error of about omega^3 dt^2 t / 24 ~ 5e-5 rad by t = 3, so
    the position matches to ~1e-4 of the amplitude."""
    (in_tmp / "one.dat").write_text("0.5 0 0 0 0 0 1.0\n")
    s = scene(initial={"file": "one.dat", "N": None, "seed": None},
              effects={"linear_gravity": {"lambda": "auto"}},
              time={"t_end": 3.0}, output={"snapshot_interval": 0.0})
    result = run_scene(s)
    lam = linear_gravity_constant(2.0, 0.75, 0.1, 1.0)
    assert result.state.x[0, 0] == pytest.approx(0.5 * np.cos(sqrt(lam) * 3.0), abs=1e-4 * 0.5)
    assert np.all(result.state.x[0, 1:] == 0.0)


def test_production_run_relaxes_onto_the_analytic_profile(in_tmp):
    """The sheet's production run (seed 42). Measured: interior (r < 0.6) rms error
    3.77 % of the central density (3.86 % before the speed work: the ringing star
    amplifies round-off; initial positions perturbed by 1e-15 give 3.80 +- 0.15 %;
    an independent implementation, docs/physics.md §16: about 4 %);
    the bound leaves room for round-off differences between machines, not for a bug."""
    result = run_scene(scene())
    assert result.summary["steps"] == 2000
    assert result.summary["density_rms_error"] < 0.045
    assert 0.6 < result.summary["outer_radius"] < 0.8
    assert result.summary["central_density"] == pytest.approx(2.83, rel=0.1)


def test_cli_run_writes_every_output(in_tmp):
    (in_tmp / "params.toml").write_text(ROOT_PARAMS.read_text())
    done = subprocess.run([sys.executable, "-m", "toystar", "run", "params.toml"],
                          capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stderr
    assert "created random_distribution.dat" in done.stderr
    assert "interior density error" in done.stdout
    out = in_tmp / "output"
    x, v, m = read_particles(in_tmp / "random_distribution.dat")
    assert len(m) == 1000 and m.sum() == pytest.approx(2.0)
    snaps = sorted(out.glob("snapshot_*.hdf5"))
    assert [p.name for p in snaps] == [f"snapshot_{k:04d}.hdf5" for k in range(21)]
    for path in (snaps[0], snaps[-1], out / "final.hdf5"):
        snap = load_snapshot(path)
        for name in ("Coordinates", "Velocities", "Masses", "ParticleIDs", "Density", "Pressure",
                     "SoundSpeed", "Acceleration", "SmoothingLength", "InternalEnergy"):
            assert snap[name].shape[0] == 1000
        assert snap.params["lambda"] == pytest.approx(2.01203286081606)
    final = load_snapshot(out / "final.hdf5")
    assert final.time == pytest.approx(20.0) and final.step == 2000
    with h5py.File(out / "final.hdf5") as f:
        assert f["Header"].attrs["NumPart_Total"][0] == 1000
    table = np.loadtxt(out / "final.dat")
    assert table.shape == (1000, 9)
    assert np.allclose(table[:, :3], final["Coordinates"]) and np.allclose(table[:, 7], final["Density"])
    xf, _, _ = read_particles(out / "final.dat")  # the final file seeds a new run
    assert np.allclose(xf, final["Coordinates"])
    summary = json.loads((out / "summary.json").read_text())
    assert summary["density_rms_error"] < 0.045
    png = (out / "radial_density.png").read_bytes()
    assert png[:8] == b"\x89PNG\r\n\x1a\n" and len(png) > 10000
    diag = np.genfromtxt(out / "diagnostics.csv", delimiter=",", names=True)
    assert diag["t"][0] == 0.0 and diag["t"][-1] == pytest.approx(20.0)


def test_run_warns_when_the_particle_mass_differs_from_M(in_tmp, caplog):
    (in_tmp / "light.dat").write_text("0.1 0 0 0 0 0 0.5\n-0.1 0 0 0 0 0 0.5\n")
    s = scene(initial={"file": "light.dat", "N": None, "seed": None}, time={"t_end": 0.02})
    with caplog.at_level("WARNING", logger="toystar"):
        run_scene(s)
    assert any("total particle mass 1 differs from [star] M = 2" in r.message for r in caplog.records)
    caplog.clear()
    (in_tmp / "right.dat").write_text("0.1 0 0 0 0 0 1.0\n-0.1 0 0 0 0 0 1.0\n")
    with caplog.at_level("WARNING", logger="toystar"):
        run_scene(scene(initial={"file": "right.dat", "N": None, "seed": None}, time={"t_end": 0.02}),
                  overwrite=True)
    assert not any("differs" in r.message for r in caplog.records)


def test_a_snapshot_lands_on_t_end_when_the_interval_divides_it_up_to_round_off(in_tmp):
    # 3 x 0.2 = 0.6000000000000001 > 0.6: the last snapshot must still be written, at t_end
    s = scene(effects={"linear_gravity": {"lambda": "auto"}}, initial={"N": 50},
              time={"t_end": 0.6, "dt": 0.01}, output={"snapshot_interval": 0.2})
    run_scene(s)
    snaps = sorted((in_tmp / "output").glob("snapshot_*.hdf5"))
    assert [p.name for p in snaps] == [f"snapshot_{k:04d}.hdf5" for k in range(4)]
    assert [load_snapshot(p).time for p in snaps] == pytest.approx([0.0, 0.2, 0.4, 0.6], abs=1e-15)
    assert load_snapshot(snaps[-1]).step == 60


def test_diagnostics_every_sets_the_rows_and_they_match_the_state(in_tmp):
    """[output] diagnostics_every = 7: a row at steps 0, 7, 14, ... and one at the end; each
    row's potential energy is sum m lambda r^2 / 2 of that step's positions."""
    s = scene(effects={"linear_gravity": {"lambda": 4.0}}, initial={"N": 20},
              time={"t_end": 0.3, "dt": 0.01}, output={"snapshot_interval": 0.0, "diagnostics_every": 7})
    result = run_scene(s)
    rows = (in_tmp / "output" / "diagnostics.csv").read_text().splitlines()
    keys = rows[0].split(",")
    steps = [int(r.split(",")[keys.index("step")]) for r in rows[1:]]
    assert steps == [0, 7, 14, 21, 28, 30]
    last = dict(zip(keys, rows[-1].split(",")))
    x, m = result.state.x, result.state.m
    assert float(last["E_potential"]) == pytest.approx(0.5 * 4.0 * np.sum(m * np.sum(x ** 2, axis=1)),
                                                       rel=1e-11)


def test_summary_reports_the_time_step_actually_used(in_tmp):
    """dt = "auto" picks its own steps, and a fixed dt's last step before a snapshot time
    is shortened to land on it: summary.json always says the mean step used, t / steps."""
    auto = run_scene(scene(time={"t_end": 0.5, "dt": "auto"}, output={"dir": "auto", "snapshot_interval": 0.0}))
    assert auto.summary["dt"] == "auto"
    assert auto.summary["dt_used"] == pytest.approx(0.5 / auto.summary["steps"], rel=1e-12)
    assert 0.0 < auto.summary["dt_used"] < 0.5
    fixed = run_scene(scene(time={"t_end": 0.25, "dt": 0.02}, output={"dir": "fixed", "snapshot_interval": 0.1}))
    assert fixed.summary["dt"] == 0.02 and fixed.summary["steps"] == 13  # 5 + 5 + 3, the last one 0.01
    assert fixed.summary["dt_used"] == pytest.approx(0.25 / 13, rel=1e-12)
