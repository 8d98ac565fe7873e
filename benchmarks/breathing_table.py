"""The figures of docs/physics.md sections 14 and 15: the breathing mode's error against
the exact R(t)/R0, and the density error of the equilibrium starts against the relaxed star.

    NUMBA_NUM_THREADS=1 python benchmarks/breathing_table.py breathing 4000,0.126,profile 4000,0.16,lattice,42
    NUMBA_NUM_THREADS=1 python benchmarks/breathing_table.py start 1000,0.2 4000,0.126

breathing N,h,distribution[,seed]: the built-in breathing scene (stretch 1.15, four periods)
with that N, h (a number, or "adaptive": eta = 2.2), distribution and seed; prints
max |R/R0 - ODE| (analysis.breathing).
start N,h: Table 1's run at that N and h (its final interior density rms error), the
initial error of the lattice and of the random sample, and the lattice after a damped
relaxation (nu = 2 to t = 6) with its rms radius against the analytic star's.
Outputs go to a temporary folder.
"""

import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path[:0] = [str(ROOT), str(ROOT / "tests")]

from scenes import scene  # noqa: E402

from toystar.analysis.breathing import compare_breathing, rms_radius_history  # noqa: E402
from toystar.analysis.diagnostics import density_error, rms_radius  # noqa: E402
from toystar.io.snapshots import load_snapshot  # noqa: E402
from toystar.physics.breathing import rms_radius_of_profile  # noqa: E402
from toystar.physics.polytrope import linear_gravity_constant  # noqa: E402
from toystar.simulation.driver import run_scene  # noqa: E402
from toystar.simulation.scene import load_scene  # noqa: E402

LAM = linear_gravity_constant(2.0, 0.75, 0.1, 1.0)


def breathing(out, N, h, distribution, seed=42):
    raw = load_scene("breathing").raw
    raw = dict(raw, initial=dict(raw["initial"], N=N, seed=seed, distribution=distribution),
               output=dict(raw["output"], snapshot_interval=0.0, plot=False),
               effects=dict(raw["effects"], pressure=dict(raw["effects"]["pressure"], h=h)))
    t0 = time.perf_counter()
    run_scene(raw, outdir=out)
    c = compare_breathing(*rms_radius_history(out), 0.75, LAM, 1.0)
    print(f"breathing N = {N}, h = {h}, {distribution}, seed {seed}: max |R/R0 - ODE| = {100 * c.max_error:.2f} %, "
          f"R/R0 from {c.measured[0]:.4f}, smallest {c.measured.min():.4f} (ODE {c.ode.min():.4f}); "
          f"{time.perf_counter() - t0:.1f} s", flush=True)


def start(out, N, h):
    effects = dict(scene()["effects"], pressure={"h": h})
    relaxed = run_scene(scene(initial={"N": N}, effects=effects, output={"snapshot_interval": 0.0}),
                        outdir=f"{out}/relaxed").summary["density_rms_error"]
    first = {}
    for kind in ("lattice", "profile"):
        run_scene(scene(initial={"N": N, "distribution": kind}, effects=effects, time={"t_end": 0.01},
                        output={"snapshot_interval": 0.0}), outdir=f"{out}/{kind}")
        s = load_snapshot(f"{out}/{kind}/snapshot_0000.hdf5")
        first[kind] = density_error(s["Coordinates"], s["Masses"], s["Density"], s.profile, 0.6)
    damped = dict(effects, damping={"nu": 2.0})
    r = run_scene(scene(initial={"N": N, "distribution": "lattice"}, effects=damped, time={"t_end": 6.0},
                        output={"snapshot_interval": 0.0}), outdir=f"{out}/damped")
    st = r.state
    ratio = rms_radius(st.x, st.m, st.m @ st.x / st.m.sum()) / rms_radius_of_profile(0.75, 1.0)
    print(f"start N = {N}, h = {h}: relaxed star {100 * relaxed:.2f} %; lattice {100 * first['lattice'][0]:.2f} % "
          f"(max {100 * first['lattice'][1]:.2f} %); random sample {100 * first['profile'][0]:.2f} %; lattice damped "
          f"(nu = 2 to t = 6, {r.summary['compute_seconds']:.1f} s) {100 * r.summary['density_rms_error']:.2f} %, "
          f"r_rms {ratio:.4f} of the analytic star's", flush=True)


def main(argv):
    what, configs = argv[0], argv[1:]
    with tempfile.TemporaryDirectory() as tmp:
        for k, config in enumerate(configs):
            fields = config.split(",")
            if what == "breathing":
                h = fields[1] if fields[1] == "adaptive" else float(fields[1])
                breathing(f"{tmp}/{k}", int(fields[0]), h, fields[2], *(int(f) for f in fields[3:]))
            else:
                start(f"{tmp}/{k}", int(fields[0]), float(fields[1]))


if __name__ == "__main__":
    main(sys.argv[1:])
