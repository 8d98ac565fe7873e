"""What bounds an affine star's error (docs/affine.md): one run of an affine scene (the
quadrupole by default) from the relaxed start with adaptive h, as affine_table.py makes
it, with snapshots every 0.25, taken apart into

- the largest eigenvalue error of I(t) against the ODE, and when it happens;
- the period of I's largest eigenvalue (from its maxima, parabola-interpolated) against
  the ODE's: a frequency error shows as a phase drift that grows with t;
- the amplitude kept: the height of each maximum above the run's lowest value, against
  the ODE's (what the mode loses);
- the non-affine kinetic energy: in each snapshot the velocities fitted by v = B x (least
  squares, mass-weighted, about the centre of mass), the kinetic energy of what is left,
  as a fraction of the run's largest kinetic energy (where the mode's energy goes);
- the trace error of I (the breathing part of the motion).

    python benchmarks/affine_mode.py -o affine-table 4000                # the quadrupole, N = 4000
    python benchmarks/affine_mode.py -o affine-table 16000 --eta 3.2     # more neighbours
    python benchmarks/affine_mode.py -o affine-table 16000 --dt 0.0025   # dt halved

The relaxed stars are shared with affine_table.py (OUT/relaxed-N<N>-adaptive*.dat); each
run's figures go to OUT/mode-<case>-N<N>-dt<dt>-eta<eta>.json and are printed.
"""

import argparse
import json
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path[:0] = [str(ROOT), str(ROOT / "benchmarks")]

import affine_table  # noqa: E402

import toystar  # noqa: E402
from toystar.analysis.affine import compare_affine, moments_history  # noqa: E402
from toystar.io.diagnostics_file import read_columns  # noqa: E402


def maxima(t, y):
    """(times, values) of the local maxima of y(t), each refined by the parabola through
    it and its two neighbours."""
    i = np.where((y[1:-1] > y[:-2]) & (y[1:-1] >= y[2:]))[0] + 1
    y0, y1, y2 = y[i - 1], y[i], y[i + 1]
    d = 0.5 * (y0 - y2) / (y0 - 2.0 * y1 + y2)
    return t[i] + d * (t[1] - t[0]), y1 - 0.25 * (y0 - y2) * d


def non_affine_energy(snapshot):
    """(kinetic energy, kinetic energy of v - B x) of one snapshot, B the mass-weighted
    least-squares velocity gradient about the centre of mass."""
    snap = toystar.load(snapshot)
    x, v, m = snap["Coordinates"], snap["Velocities"], snap["Masses"]
    v = v - np.average(v, axis=0, weights=m)
    w = np.sqrt(m)[:, None]
    B = np.linalg.lstsq(x * w, v * w, rcond=None)[0]
    rest = v - x @ B
    return 0.5 * float(np.sum(m[:, None] * v * v)), 0.5 * float(np.sum(m[:, None] * rest * rest))


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("N", type=int)
    p.add_argument("-o", "--output", required=True, help="folder: the relaxed stars, the runs and their figures")
    p.add_argument("--case", default="quadrupole", choices=("quadrupole", "spheroid", "tumbling"))
    p.add_argument("--dt", type=float, default=0.005)
    p.add_argument("--eta", type=float, default=2.6)
    p.add_argument("--t-end", type=float, default=10.0)
    p.add_argument("--relax-time", type=float, default=10.0,
                   help="of the relaxed start (default 10, as affine_table.py)")
    a = p.parse_args(argv)
    affine_table.ETA = a.eta
    out = Path(a.output)
    out.mkdir(parents=True, exist_ok=True)
    start = affine_table.relaxed_file(out, a.N, "adaptive", a.t_end, a.dt, a.relax_time)
    scene = affine_table.case_scene(a.case, a.N, "adaptive", a.t_end, a.dt, start)
    scene["output"] = dict(scene["output"], snapshot_interval=0.25)
    tag = f"{a.case}-N{a.N}-dt{a.dt:g}-eta{a.eta:g}"
    run_dir = out / f"run-{tag}"
    s = toystar.run(scene, outdir=run_dir, overwrite=True).summary

    t, I, L = moments_history(read_columns(run_dir / "diagnostics.csv"))
    initial, star = scene["initial"], scene["star"]
    A0 = np.array(initial.get("deform", np.eye(3)), dtype=float)
    Adot0 = np.array(initial.get("velocity_gradient", np.zeros((3, 3))), dtype=float)
    c = compare_affine(t, I, L, star["M"], A0, Adot0, s["lambda"], 1.0 + 1.0 / star["n"])
    run, ode = c.eigenvalues[:, 2], c.ode_eigenvalues[:, 2]
    (tm, ym), (to, yo) = maxima(t, run), maxima(t, ode)
    k = min(len(tm), len(to))
    energies = np.array([non_affine_energy(f) for f in sorted(run_dir.glob("snapshot_*.hdf5"))])
    figures = {
        "N": int(s["N"]), "eta": a.eta, "dt": a.dt,
        "max_eigenvalue_error": c.max_eigenvalue_error, "at_t": float(t[np.argmax(c.eigenvalue_error)]),
        "period_error": float((tm[k - 1] - tm[0]) / (to[k - 1] - to[0]) - 1.0) if k > 1 else None,
        "last_peak_shift": float(tm[k - 1] - to[k - 1]),
        "amplitude_kept": ((ym[:k] - run.min()) / (yo[:k] - ode.min())).round(4).tolist(),
        "non_affine_energy_fraction": float(energies[:, 1].max() / energies[:, 0].max()),
        "trace_error": float(np.max(np.abs(c.eigenvalues.sum(1) / c.ode_eigenvalues.sum(1) - 1.0))),
        "compute_seconds": s["compute_seconds"],
    }
    (out / f"mode-{tag}.json").write_text(json.dumps(figures, indent=1))
    print(f"{a.case}, N = {figures['N']}, eta = {a.eta:g}, dt = {a.dt:g}: max eigenvalue error "
          f"{100 * figures['max_eigenvalue_error']:.3g} % at t = {figures['at_t']:.2f}; period "
          f"{100 * figures['period_error']:+.3g} % (last maximum {figures['last_peak_shift']:+.4f} in t); "
          f"amplitude kept {figures['amplitude_kept'][-1]:.3f} at the last maximum; non-affine kinetic energy "
          f"{100 * figures['non_affine_energy_fraction']:.2g} % of the largest; trace error "
          f"{100 * figures['trace_error']:.2g} %")
    return figures


if __name__ == "__main__":
    main()
