"""The sheet's algorithm is the sheet's algorithm: 50 steps of the production scene
from a fixed particle file give the positions, velocities and densities that the code
before the core redesign gave (tests/data/production_50_steps.npz, made by
tests/data/make_production_50_steps.py at commit 2961c52). Round-off alone moves them
by ~1e-14 at t = 0.5; a change of the physics or of the integrator by far more."""

from pathlib import Path

import numpy as np
from scenes import scene

from toystar.io.particles import write_particles
from toystar.simulation.driver import run_scene

DATA = Path(__file__).resolve().parent / "data" / "production_50_steps.npz"


def test_production_scene_50_steps_equal_the_pre_redesign_code(in_tmp):
    ref = np.load(DATA)
    write_particles(in_tmp / "ini.dat", ref["x0"], ref["v0"], ref["m0"])
    s = scene(initial={"file": "ini.dat", "N": None, "seed": None}, time={"t_end": 0.5},
              output={"snapshot_interval": 0.0})
    state = run_scene(s).state
    assert state.step == int(ref["steps"]) == 50
    for name, got, want in (("x", state.x, ref["x"]), ("v", state.v, ref["v"]),
                            ("density", state.fields["density"], ref["density"])):
        worst = float(np.max(np.abs(got - want)))
        assert worst <= 1e-10, f"{name} differs from the pre-redesign code by {worst:.3g}"
