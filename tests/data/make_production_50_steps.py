"""Make tests/data/production_50_steps.npz with the pre-redesign code.

    git worktree add /tmp/pre 2961c52
    python tests/data/make_production_50_steps.py /tmp/pre

It imports toystar from the given checkout (commit 2961c52, before the core redesign),
runs 50 steps of the production scene from the mk_ini ball (seed 42) and stores the
initial particles and the state at t = 0.5.
"""
import sys
import tempfile

import numpy as np

sys.path.insert(0, sys.argv[1])
import toystar  # noqa: E402

assert toystar.__file__.startswith(sys.argv[1]), toystar.__file__
from toystar.driver import run_scene  # noqa: E402
from toystar.particles import read_particles, write_particles  # noqa: E402
from toystar.polytrope import sample_ball  # noqa: E402

x0, v0, m0 = sample_ball(1000, 0.75, 2.0, 42)
d = tempfile.mkdtemp()
write_particles(f"{d}/ini.dat", x0, v0, m0)
x0, v0, m0 = read_particles(f"{d}/ini.dat")  # what the run reads (text round trip)
scene = {"title": "toystar", "star": {"n": 1.0, "K": 0.1, "R": 0.75, "M": 2.0},
 "initial": {"file": f"{d}/ini.dat"},
 "time": {"t_end": 0.5, "dt": 0.01, "integrator": "leapfrog"},
 "output": {"dir": f"{d}/out", "snapshot_interval": 0.0, "plot": False},
 "effects": {"pressure": {"h": 0.2, "kernel": "cubic_spline"}, "linear_gravity": {"lambda": "auto"},
             "damping": {"nu": 0.1}}}
res = run_scene(scene)
s = res.state
print(s.step, s.t)
np.savez_compressed(__file__.replace("make_production_50_steps.py", "production_50_steps.npz"), x0=x0, v0=v0, m0=m0,
    x=s.x, v=s.v, density=s.fields["density"], steps=s.step, t=s.t)
