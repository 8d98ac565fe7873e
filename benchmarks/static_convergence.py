"""The relaxed star's interior density error against N, fixed h against adaptive
smoothing lengths (docs/adaptive-h.md): the production scene from the
mk_ini ball, relaxed with nu = 2 to t = 6 (dt = 0.01), no snapshots.

    python benchmarks/static_convergence.py 4000,fixed 4000,adaptive 32000,adaptive,wendland_c4,3.2

Each argument is N,smoothing[,kernel[,eta]] (smoothing "fixed": h = 0.2 (1000/N)^(1/3);
"adaptive": h = "adaptive" with eta, default 2.2). Prints one JSON line a run: the rms
and max interior error (of rho(0)), the time loop's seconds, the list builds, the
range of H.
"""

import json
import sys
import tempfile

from bench_measurements import bench_scene, scaled_h

from toystar.simulation.driver import run_scene


def relaxed(n, smoothing, kernel="cubic_spline", eta=2.2, outdir=None):
    s = bench_scene(n=n, h=scaled_h(n), outdir=outdir, snapshot_interval=0.0, t_end=6.0)
    s["effects"]["damping"]["nu"] = 2.0
    s["effects"]["pressure"]["kernel"] = kernel
    if smoothing == "adaptive":
        s["effects"]["pressure"].update(h="adaptive", eta=eta)
    r = run_scene(s)
    S = r.summary
    return {"N": n, "smoothing": smoothing, "kernel": kernel, "eta": eta if smoothing == "adaptive" else None,
            "rms": S["density_rms_error"], "max": S["density_max_error"], "loop_s": S["compute_seconds"],
            "builds": S["neighbour_list_builds"], "H_min": float(r.state.h.min()), "H_max": float(r.state.h.max())}


if __name__ == "__main__":
    for arg in sys.argv[1:]:
        fields = arg.split(",")
        with tempfile.TemporaryDirectory() as tmp:
            print(json.dumps(relaxed(int(fields[0]), fields[1], *fields[2:3], *(float(f) for f in fields[3:4]),
                                     outdir=tmp)), flush=True)
