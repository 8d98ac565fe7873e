"""What accuracy costs, by scheme (issue 32, docs/accuracy.md): affine toy stars against
their exact ODE at several N, from the raw lattice or from SPH's own equilibrium, with the
largest error over the run, its fitted order in the mean spacing and the time loop's time.

    python benchmarks/affine_accuracy.py -o affine-accuracy                       # every case, N = 1000 2000 4000
    python benchmarks/affine_accuracy.py -o affine-accuracy --cases static,quadrupole --N 16000
    python benchmarks/affine_accuracy.py -o affine-accuracy --start relaxed --scheme standard
    python benchmarks/affine_accuracy.py -o /tmp/aa-quick --quick                 # N = 500 1000, t <= 0.5
    python benchmarks/affine_accuracy.py -o affine-accuracy --N 1000,2000,4000,16000 --table-only

The cases (every one the toy star of the built-in affine scenes, Wendland C4 with
adaptive h, eta = 2.6, dt = 0.005, nu = 0, no viscosity):

- static: the star undeformed, A = I, at rest: the start's own floor;
- quadrupole: the `quadrupole` scene, A(0) = diag(1.1, 1.1^-1/2, 1.1^-1/2), at rest;
- spheroid: the `rotating-spheroid` scene, the steady oblate spheroid a = 1.2;
- tumbling-strong: the `tumbling-strong` scene (singular values of A over 0.73-1.36);
- shear: the undeformed star started in a simple shear, A(0) = I, A'(0) = 0.8 e_x e_y^T
  (half strain, half spin; singular values of A over 0.81-1.25): a deformation that
  starts from the star at rest in shape and owes all of it to the flow.

The error is the run's summary's largest relative error over t <= t_end of the sorted
eigenvalues of I(t) against the ODE (toystar.analysis.affine.compare_affine); the order p
is the least-squares slope of log(error) against log(N^(-1/3)) (error ~ spacing^p); the
time is the time loop's (``compute_seconds``, wall clock, and its CPU time), every run
on --threads numba threads (default 1). On a shared machine the wall times are not quiet
figures: say so where they are quoted.

The scheme: --scheme picks an entry of SCHEMES, the ``--set`` texts that select it in a
scene (the standard grad-h scheme is the scenes' default and sets nothing). A new scheme
is one line there. The relaxed start is ``toystar relax`` of the case's star (undeformed,
nu = 2, t = --relax-time) under the same scheme and smoothing, cached as
OUT/relaxed-N<N>-eta<eta>-<scheme>.dat. Every run's figures are cached in
OUT/affine_accuracy.json under their key, so a rerun (or a larger one) runs only what is
missing; the table is printed and written to OUT/affine_accuracy.md.
"""

import argparse
import json
import math
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

import toystar  # noqa: E402
from toystar.simulation.runtime import numba_threads  # noqa: E402
from toystar.simulation.scene import apply_overrides, dump_toml, load_scene  # noqa: E402
from toystar.tools.relax import relax  # noqa: E402

# scheme -> the --set texts that select it in a scene (one line a scheme)
SCHEMES = {
    "standard": (),
    "iad": ('effects.pressure.scheme="iad"',),
}
IDENTITY = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]
# case -> (built-in scene, [initial] keys replaced: None removes the key)
CASES = {
    "static": ("quadrupole", {"deform": IDENTITY}),
    "quadrupole": ("quadrupole", {}),
    "spheroid": ("rotating-spheroid", {}),
    "tumbling-strong": ("tumbling-strong", {}),
    "shear": ("quadrupole", {"deform": IDENTITY,
                             "velocity_gradient": [[0.0, 0.8, 0.0], [0.0, 0.0, 0.0], [0.0, 0.0, 0.0]]}),
}


def case_scene(case, N, scheme, eta, t_end, dt, start_file=None):
    """The scene tables of one run: the case's built-in scene at N (or from start_file,
    whose rows decide N), with the scheme, eta, t_end and dt, without snapshots or figures."""
    name, changes = CASES[case]
    raw = load_scene(name).raw
    initial = dict(raw["initial"], N=N)
    for key, value in changes.items():
        if value is None:
            initial.pop(key, None)
        else:
            initial[key] = value
    if start_file is not None:
        initial.pop("N")
        initial["file"] = str(start_file)
    pressure = dict(raw["effects"]["pressure"], h="adaptive", eta=eta)
    raw = dict(raw, initial=initial, effects=dict(raw["effects"], pressure=pressure),
               time=dict(raw["time"], t_end=t_end, dt=dt),
               output=dict(raw["output"], snapshot_interval=0.0, plot=False))
    return apply_overrides(raw, SCHEMES[scheme])


def relaxed_file(out, case, N, scheme, eta, dt, t_relax, threads):
    """OUT/relaxed-N<N>-eta<eta>-<scheme>[-t<t>].dat: ``toystar relax`` of the star (every
    case's star is the same one: relax drops the affine start) under that scheme."""
    path = out / f"relaxed-N{N}-eta{eta:g}-{scheme}{'' if t_relax == 10.0 else f'-t{t_relax:g}'}.dat"
    if not path.exists():
        scene_file = out / f"relax-N{N}-eta{eta:g}-{scheme}.toml"
        scene_file.write_text(dump_toml(case_scene(case, N, scheme, eta, t_relax, dt)))
        t0 = time.perf_counter()
        with numba_threads(threads):
            relax(scene_file, path, t_relax=t_relax)
        print(f"relaxed N = {N} ({scheme}, eta = {eta:g}): {path.name} ({time.perf_counter() - t0:.0f} s)",
              flush=True)
    return path


def key_of(case, N, a):
    return f"{case}/{a.scheme}/{a.start}/N{N}/eta{a.eta:g}/dt{a.dt:g}/t{a.t_end:g}"


def measure(out, results, case, N, a):
    """The figures of one run, cached in `results` (and OUT/affine_accuracy.json)."""
    key = key_of(case, N, a)
    if key in results:
        return results[key]
    start = (relaxed_file(out, case, N, a.scheme, a.eta, a.dt, a.relax_time, a.threads)
             if a.start == "relaxed" else None)
    scene = case_scene(case, N, a.scheme, a.eta, a.t_end, a.dt, start)
    with tempfile.TemporaryDirectory(prefix="affine-accuracy-") as tmp:
        s = toystar.run(scene, outdir=Path(tmp) / "run", threads=a.threads).summary
    results[key] = {"case": case, "scheme": a.scheme, "start": a.start, "N": int(s["N"]), "N_asked": N,
                    "eta": a.eta, "dt": a.dt, "t_end": a.t_end, "threads": a.threads,
                    "max_eigenvalue_error": s["affine_max_eigenvalue_error"],
                    "rotation_error": s.get("affine_rotation_error"),
                    "max_axis_angle_degrees": s.get("affine_max_axis_angle_degrees"),
                    "loop_seconds": s["compute_seconds"], "loop_cpu_seconds": s["compute_cpu_seconds"],
                    "steps": s["steps"]}
    (out / "affine_accuracy.json").write_text(json.dumps(results, indent=1))
    e = results[key]
    print(f"{key}: N = {e['N']}, max eigenvalue error {100 * e['max_eigenvalue_error']:.3g} % "
          f"(loop {e['loop_seconds']:.0f} s wall, {e['loop_cpu_seconds']:.0f} s CPU)", flush=True)
    return e


def convergence_order(Ns, errors):
    """p of error ~ (N^(-1/3))^p: the least-squares slope of log(error) against log(N^(-1/3))."""
    spacing = np.asarray(Ns, dtype=np.float64) ** (-1.0 / 3.0)
    return float(np.polyfit(np.log(spacing), np.log(np.asarray(errors, dtype=np.float64)), 1)[0])


def table(results, cases, Ns, a):
    """The markdown table: a row a case, the error at each N, the order p, the loop times."""
    head = (f"scheme {a.scheme}, {a.start} start, Wendland C4, adaptive h (eta = {a.eta:g}), dt = {a.dt:g}, "
            f"t <= {a.t_end:g}, nu = 0, {a.threads} thread(s): the largest relative eigenvalue error of I(t) "
            f"against the ODE; the time loop's wall-clock (CPU) seconds")
    lines = [head, "", "| case | " + " | ".join(f"N = {N}" for N in Ns) + " | order p | loop s, wall (CPU) |",
             "| --- |" + " ---: |" * (len(Ns) + 2)]
    for case in cases:
        got = [results.get(key_of(case, N, a)) for N in Ns]
        done = [e for e in got if e is not None]
        p = (convergence_order([e["N"] for e in done], [e["max_eigenvalue_error"] for e in done])
             if len(done) > 1 else math.nan)
        cells = [f"{100 * e['max_eigenvalue_error']:.3g} %" if e else "–" for e in got]
        times = ", ".join(f"{e['loop_seconds']:.3g} ({e['loop_cpu_seconds']:.3g})" if e else "–" for e in got)
        lines.append(f"| {case} | " + " | ".join(cells) + f" | {p:.2f} | {times} |")
    return "\n".join(lines)


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("-o", "--output", required=True, help="folder: affine_accuracy.json, .md and the relaxed stars")
    p.add_argument("--cases", default=",".join(CASES), help=f"of {', '.join(CASES)}")
    p.add_argument("--N", default="1000,2000,4000", help="particle numbers (default 1000,2000,4000; up to 32000)")
    p.add_argument("--start", choices=("raw", "relaxed"), default="raw",
                   help="raw: the stretch-mapped lattice; relaxed: toystar relax of it (default raw)")
    p.add_argument("--scheme", choices=tuple(SCHEMES), default="standard")
    p.add_argument("--eta", type=float, default=2.6, help="H = eta (m/rho)^(1/3) (default 2.6, the scenes')")
    p.add_argument("--t-end", type=float, default=10.0)
    p.add_argument("--dt", type=float, default=0.005)
    p.add_argument("--relax-time", type=float, default=10.0)
    p.add_argument("--threads", type=int, default=1, help="numba threads a run (default 1)")
    p.add_argument("--quick", action="store_true", help="N = 500 and 1000, t <= 0.5, relaxed for t = 0.5")
    p.add_argument("--table-only", action="store_true", help="run nothing: the table of the runs cached in OUT")
    a = p.parse_args(argv)
    if a.quick:
        a.N, a.t_end, a.relax_time = "500,1000", 0.5, 0.5
    cases = [c for c in a.cases.split(",") if c]
    for c in cases:
        if c not in CASES:
            p.error(f"--cases: unknown case {c!r} (one of {', '.join(CASES)})")
    try:
        Ns = sorted({int(n) for n in a.N.split(",") if n})
    except ValueError:
        p.error(f"--N: expected numbers separated by commas, got {a.N!r}")
    if not Ns or min(Ns) < 100 or max(Ns) > 32000:
        p.error(f"--N: every N must be within 100-32000, got {a.N!r}")
    out = Path(a.output)
    out.mkdir(parents=True, exist_ok=True)
    store = out / "affine_accuracy.json"
    results = json.loads(store.read_text()) if store.exists() else {}
    for N in [] if a.table_only else Ns:  # the small runs first
        for case in cases:
            measure(out, results, case, N, a)
    text = table(results, cases, Ns, a)
    (out / "affine_accuracy.md").write_text(text + "\n")
    print("\n" + text)
    return results


if __name__ == "__main__":
    main()
