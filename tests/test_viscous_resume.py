"""A resumed viscous run is the uninterrupted run, bit for bit (issue 28, item 8): the
viscous force depends on the velocities, and the first force after a resume must see
the velocities the uninterrupted run's force saw (the kicked ones), not the
synchronous ones a snapshot holds."""

import shutil

import numpy as np
import pytest

from toystar.io.snapshots import load_snapshot
from toystar.simulation.driver import resume_run, run_scene


def _collision(dt, integrator, smoothing, switch="none"):
    """Two small stars meeting head-on under the viscosity (collision-fast, smaller)."""
    bodies = [{"N": 120, "R": 0.6, "M": 1.0, "seed": 31 + k, "offset": [sign * 0.65, 0.0, 0.0],
               "velocity": [-sign * 0.8, 0.0, 0.0], "centre": True} for k, sign in enumerate((-1.0, 1.0))]
    pressure = {"h": 0.25} if smoothing == "fixed" else {"h": "adaptive", "eta": 1.6}
    return {"title": "viscous-resume", "initial": {"bodies": bodies},
            "time": {"t_end": 0.6, "dt": dt, "integrator": integrator},
            "output": {"snapshot_interval": 0.1, "plot": False},
            "effects": {"pressure": pressure, "linear_gravity": {}, "viscosity": {"alpha": 1.0, "beta": 2.0,
                                                                          "switch": switch}}}


@pytest.mark.parametrize("dt, integrator, smoothing, switch", [
    (0.01, "leapfrog", "fixed", "none"), ("auto", "leapfrog", "fixed", "none"), (0.01, "yoshida4", "fixed", "none"),
    (0.01, "euler", "fixed", "none"), (0.01, "leapfrog", "adaptive", "none"),
    ("auto", "leapfrog", "fixed", "cullen-dehnen"), (0.01, "yoshida4", "fixed", "cullen-dehnen"),
    (0.01, "leapfrog", "adaptive", "cullen-dehnen")])
def test_resumed_viscous_run_is_the_uninterrupted_run_bit_for_bit(tmp_path, dt, integrator, smoothing, switch):
    """Cut after snapshot 2 (t = 0.2, the stars in contact: the viscosity is working),
    resumed: the same final positions, velocities and energy books, bit for bit; with
    the Cullen-Dehnen switch its alpha_i too (its state: the previous step's div v and
    the alpha_i the last force read, in the snapshot's restart data)."""
    whole = tmp_path / "whole"
    run_scene(_collision(dt, integrator, smoothing, switch), outdir=whole)
    cut = tmp_path / "cut"
    shutil.copytree(whole, cut)
    for path in cut.iterdir():
        if (path.name.startswith("snapshot_") and int(path.name[9:13]) > 2
                or path.name.startswith(("final", "summary"))):
            path.unlink()
    resume_run(cut)
    a, b = load_snapshot(whole / "final.hdf5"), load_snapshot(cut / "final.hdf5")
    assert b.time == a.time and b.step == a.step
    assert np.array_equal(a["Coordinates"], b["Coordinates"])
    assert np.array_equal(a["Velocities"], b["Velocities"])
    if switch != "none":
        assert np.max(a["ViscosityParameters"]) > 0.5  # the switch is on in the contact
        assert np.array_equal(a["ViscosityParameters"], b["ViscosityParameters"])
    assert (cut / "diagnostics.csv").read_bytes() == (whole / "diagnostics.csv").read_bytes()
