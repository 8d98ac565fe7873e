"""The Cullen & Dehnen (2010) viscosity switch in runs (docs/viscosity.md, "The viscosity
switch"): it leaves the quadrupole mode of an oscillating star alone, which a constant
alpha damps, and is on in a collision's shock."""

import tomllib

import h5py
import numpy as np

from toystar.simulation.driver import run_scene
from toystar.simulation.scene import builtin_scenes

PERIOD = 3.13  # the quadrupole's, 2 pi / sqrt(2 lambda)


def quadrupole_amplitude(outdir, t_end):
    """Half the peak-to-peak of I_xx - (I_yy + I_zz)/2 over the last period before t_end."""
    d = np.genfromtxt(outdir / "diagnostics.csv", delimiter=",", names=True)
    q = d["Ixx"] - 0.5 * (d["Iyy"] + d["Izz"])
    last = d["t"] >= t_end - PERIOD
    return 0.5 * (q[last].max() - q[last].min())


def builtin(name, **time):
    scene = tomllib.loads(builtin_scenes()[name].read_text())
    scene["time"].update(time)
    return scene


def test_the_switch_keeps_the_quadrupole_that_a_constant_alpha_damps(tmp_path):
    """The built-in quadrupole at N = 1000, dt = 0.01, two periods: alpha = 1, beta = 2
    without a switch keep 85.8 % of the inviscid run's amplitude, with the switch 97.9 %
    (measured; at N = 4000 and t = 10: 82.2 % and 100.1 %). The stars' inside, where
    the mode's energy is, keeps alpha_i small (mean 0.04 measured)."""
    t_end, kept = 2 * PERIOD, {}
    for switch in ("inviscid", "none", "cullen-dehnen"):
        scene = builtin("quadrupole", t_end=t_end, dt=0.01)
        scene["initial"]["N"] = 1000
        scene["output"].update(dir=str(tmp_path / switch), plot=False, snapshot_interval=0.0)
        if switch != "inviscid":
            scene["effects"]["viscosity"] = {"alpha": 1.0, "beta": 2.0, "switch": switch}
        result = run_scene(scene)
        kept[switch] = quadrupole_amplitude(result.outdir, t_end)
    assert kept["cullen-dehnen"] > 0.97 * kept["inviscid"]
    assert kept["none"] < 0.90 * kept["inviscid"]
    with h5py.File(result.outdir / "final.hdf5") as f:
        x, alpha = f["Toystar/Coordinates"][:], f["PartType0/ViscosityParameters"][:]
    inside = np.linalg.norm(x - x.mean(axis=0), axis=1) < 0.4
    assert np.mean(alpha[inside]) < 0.1


def test_alpha_rises_in_the_collisions_shock(tmp_path):
    """collision-fast (which names the switch), alpha_i = 0 at the start: at t = 0.3, the
    stars in contact, the particles within 0.1 of the contact plane have alpha_i near
    alpha = 1 (mean 0.93 measured; 0.74 at t = 0.05, just after the touch). (The far
    halves are no quiet stars to compare with: each body, of half the mass in the
    merged star's linear gravity, contracts; its inside reaches 0.73 by t = 0.3.)"""
    scene = builtin("collision-fast", t_end=0.3)
    assert scene["effects"]["viscosity"]["switch"] == "cullen-dehnen"
    scene["output"].update(dir=str(tmp_path / "out"), plot=False)
    result = run_scene(scene)
    with h5py.File(result.outdir / "final.hdf5") as f:
        x, alpha = f["Toystar/Coordinates"][:, 0], f["PartType0/ViscosityParameters"][:]
    assert np.mean(alpha[np.abs(x) < 0.1]) > 0.8
    assert result.summary["viscosity_alpha_max"] <= 1.0
