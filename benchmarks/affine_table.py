"""The table of docs/affine.md: affine toy stars (quadrupole, rotating spheroid, tumbling)
against their exact ODE, from a raw lattice and from SPH's own equilibrium
(``toystar relax``), with adaptive and fixed smoothing lengths; and the convergence in N
of the relaxed, adaptive runs with its fitted order.

    python benchmarks/affine_table.py -o affine-table --plot docs/affine_convergence.png
    python benchmarks/affine_table.py -o affine-table --cases spheroid --starts relaxed \
        --smoothing adaptive --convergence-N "" --dt 0.0025
    python benchmarks/affine_table.py --quick -o /tmp/affine-quick

The first makes the table (N = 4000; --table-N) and the convergence (--convergence-N, of
--convergence-cases) and draws the convergence figure; the second the spheroid with dt
halved (benchmarks/affine_mode.py takes one run apart: what bounds it); --quick a smoke
test (N = 1000 and 2000, t <= 2, relaxed for t = 2).

Every run is a built-in scene (quadrupole, rotating-spheroid, tumbling; "floor" is the
quadrupole's star undeformed, A(0) = 1, at rest) through toystar.run, with N, the
smoothing and the start overridden as ``--set`` would. The error is the summary's
largest relative eigenvalue error of I(t) against the ODE over t <= t_end; the spheroid
adds its rotation angle's error, the tumbling star its principal axes' largest angle.

Smoothing: "adaptive" is the scenes' own (Wendland C4, H_i = eta (m_i/rho_i)^(1/3),
eta = 2.6, about 4 pi/3 eta^3 = 74 neighbours); "fixed" is one H for all particles with the
same mean neighbour count over the analytic star's particles,
H = eta (m / <rho>)^(1/3) with <rho> = (1/M) integral rho^2 dV (15 M / (14 pi R^3) for the
toy star's n = 1 profile): H = 0.176 at N = 4000.

The relaxed start is ``toystar relax`` of the scene's star at that N and smoothing (t = 10,
nu = 2), cached as OUT/relaxed-N<N>-<smoothing>.dat; each run's figures are cached in
OUT/affine_table.json under their key, so that a rerun (or a larger one) runs only what is
missing. The convergence order p is the least-squares slope of log(error) against
log(N^(-1/3)) (the mean particle spacing): error ~ spacing^p.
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
from toystar.physics.polytrope import analytic_density  # noqa: E402
from toystar.simulation.scene import dump_toml, load_scene  # noqa: E402
from toystar.tools.relax import relax  # noqa: E402

SCENES = {"floor": "quadrupole", "quadrupole": "quadrupole", "spheroid": "rotating-spheroid",
          "tumbling": "tumbling"}
CASES = tuple(SCENES)
ROW_NAMES = {"floor": "undeformed, at rest (the start's floor)", "quadrupole": "`quadrupole`",
             "spheroid": "`rotating-spheroid` (rotation angle)", "tumbling": "`tumbling` (principal axes)"}
IDENTITY = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]
ETA = 2.6  # the scenes' (--eta changes it: the neighbour count, 4 pi/3 eta^3, of both smoothings)


def fixed_h(raw, N):
    """The one smoothing length H with the adaptive runs' mean neighbour count over the
    analytic star's particles: 4 pi/3 H^3 <rho>/m = 4 pi/3 eta^3."""
    star = raw["star"]
    M, R, K, n = star["M"], star["R"], star["K"], star["n"]
    r = np.linspace(0.0, R, 20001)
    rho = analytic_density(r, M, R, K, n)
    f = 4.0 * np.pi * r * r * rho * rho
    mean_rho = float(np.sum(0.5 * (f[1:] + f[:-1]) * np.diff(r))) / M
    return ETA * (M / N / mean_rho) ** (1.0 / 3.0)


def case_scene(case, N, smoothing, t_end, dt, start_file=None):
    """The tables of one run: the built-in scene of `case` at N (or from start_file, at
    rest, whose rows decide N), with the smoothing, t_end and dt given."""
    raw = load_scene(SCENES[case]).raw
    initial = dict(raw["initial"], N=N)
    if case == "floor":
        initial["deform"] = IDENTITY
    if start_file is not None:
        initial.pop("N")
        initial["file"] = str(start_file)
    pressure = dict(raw["effects"]["pressure"])
    if smoothing == "fixed":
        pressure = {"h": fixed_h(raw, N), "kernel": pressure["kernel"]}
    else:
        pressure.update(h="adaptive", eta=ETA)
    return dict(raw, initial=initial, effects=dict(raw["effects"], pressure=pressure),
                time=dict(raw["time"], t_end=t_end, dt=dt),
                output=dict(raw["output"], snapshot_interval=0.0, plot=False))


def relaxed_file(out, N, smoothing, t_end, dt, t_relax):
    """OUT/relaxed-N<N>-<smoothing>.dat: `toystar relax` of the quadrupole scene's star
    (every case's star is the same: relax drops the deformation) at N and that smoothing."""
    path = out / (f"relaxed-N{N}-{smoothing}{'' if t_relax == 10.0 else f'-t{t_relax:g}'}"
                  f"{'' if ETA == 2.6 else f'-eta{ETA:g}'}.dat")
    if not path.exists():
        scene_file = out / f"relax-N{N}-{smoothing}.toml"
        scene_file.write_text(dump_toml(case_scene("quadrupole", N, smoothing, t_end, dt)))
        t0 = time.perf_counter()
        relax(scene_file, path, t_relax=t_relax)
        print(f"relaxed N = {N}, {smoothing}: {path.name} ({time.perf_counter() - t0:.0f} s)", flush=True)
    return path


def measure(out, results, case, start, smoothing, N, t_end, dt, t_relax):
    """The figures of one run (cached in `results` under its key)."""
    key = f"{case}/{start}/{smoothing}/N{N}/dt{dt:g}/t{t_end:g}" + ("" if ETA == 2.6 else f"/eta{ETA:g}")
    if key in results:
        return results[key]
    start_file = relaxed_file(out, N, smoothing, t_end, dt, t_relax) if start == "relaxed" else None
    scene = case_scene(case, N, smoothing, t_end, dt, start_file)
    with tempfile.TemporaryDirectory(prefix="affine-table-") as tmp:
        r = toystar.run(scene, outdir=Path(tmp) / "run")
    s = r.summary
    results[key] = {"case": case, "start": start, "smoothing": smoothing, "N": int(s["N"]), "N_asked": N, "eta": ETA,
                    "dt": dt, "t_end": t_end, "h": scene["effects"]["pressure"]["h"],
                    "max_eigenvalue_error": s["affine_max_eigenvalue_error"],
                    "rotation_error": s.get("affine_rotation_error"),
                    "max_axis_angle_degrees": s.get("affine_max_axis_angle_degrees"),
                    "compute_seconds": s["compute_seconds"]}
    (out / "affine_table.json").write_text(json.dumps(results, indent=1))
    e = results[key]
    print(f"{key}: N = {e['N']}, max eigenvalue error {100 * e['max_eigenvalue_error']:.3g} %"
          + (f", rotation {100 * e['rotation_error']:+.3g} %" if e["rotation_error"] is not None else "")
          + (f", axes {e['max_axis_angle_degrees']:.3g} deg" if case == "tumbling" else "")
          + f" ({s['compute_seconds']:.0f} s)", flush=True)
    return e


def cell(e, case):
    if e is None:
        return "–"
    text = f"{100 * e['max_eigenvalue_error']:.3g} %"
    if case == "spheroid" and e["rotation_error"] is not None:
        text += f" ({100 * e['rotation_error']:+.3g} %)"
    if case == "tumbling" and e["max_axis_angle_degrees"] is not None:
        text += f" ({e['max_axis_angle_degrees']:.2g}°)"
    return text


def convergence_order(Ns, errors):
    """p of error ~ (N^(-1/3))^p: the least-squares slope of log(error) against log(N^(-1/3))."""
    spacing = np.asarray(Ns, dtype=np.float64) ** (-1.0 / 3.0)
    return float(np.polyfit(np.log(spacing), np.log(np.asarray(errors)), 1)[0])


def plot_convergence(path, series, t_end):
    """The error against N on log axes, one line per series, its fitted order in the legend."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.ticker import FixedLocator, FuncFormatter, LogLocator, NullFormatter, NullLocator

    fig, ax = plt.subplots(figsize=(6.4, 4.6))
    Ns = sorted({N for points in series.values() for N, _ in points})
    for (label, points), marker in zip(series.items(), "osD^v", strict=False):
        N, err = np.array(points, dtype=np.float64).T
        p = convergence_order(N, err) if len(N) > 1 else float("nan")
        ax.loglog(N, 100 * err, marker + "-", label=f"{label} (order p = {p:.2f})")
    ax.xaxis.set_major_locator(FixedLocator(Ns))
    ax.xaxis.set_minor_locator(NullLocator())
    ax.xaxis.set_major_formatter(FuncFormatter(lambda v, _: f"{v:.0f}"))
    ax.yaxis.set_major_locator(LogLocator(subs=(1.0, 2.0, 5.0)))
    ax.yaxis.set_major_formatter(FuncFormatter(lambda v, _: f"{v:g}"))
    ax.yaxis.set_minor_formatter(NullFormatter())
    ax.set_xlabel("particles N (mean spacing ~ N^(-1/3))")
    ax.set_ylabel(f"largest error over t ≤ {t_end:g} [%]")
    ax.set_title("Affine stars from the relaxed start, adaptive h (Wendland C4, η = 2.6):\n"
                 "error against N, p the order in the mean spacing", fontsize=9.5)
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.16), fontsize=8, frameon=False)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("-o", "--output", required=True, help="folder: affine_table.json and the relaxed files")
    p.add_argument("--quick", action="store_true", help="N = 1000 (table) and 1000, 2000 (convergence), t <= 2")
    p.add_argument("--cases", default=",".join(CASES), help=f"of {', '.join(CASES)}")
    p.add_argument("--starts", default="raw,relaxed", help="raw, relaxed")
    p.add_argument("--smoothing", default="adaptive,fixed", help="adaptive, fixed")
    p.add_argument("--table-N", type=int, default=4000, help="N of the table (default 4000)")
    p.add_argument("--convergence-N", "--N", dest="convergence_N", default="1000,2000,4000,8000,16000",
                   help="N of the convergence (relaxed, adaptive; '' for none)")
    p.add_argument("--convergence-cases", default="quadrupole,spheroid")
    p.add_argument("--t-end", type=float, default=10.0)
    p.add_argument("--dt", type=float, default=0.005)
    p.add_argument("--relax-time", type=float, default=10.0)
    p.add_argument("--eta", type=float, default=2.6, help="eta of both smoothings (default 2.6, the scenes')")
    p.add_argument("--plot", help="draw the convergence figure (a PNG)")
    a = p.parse_args(argv)
    global ETA
    ETA = a.eta
    if a.quick:
        a.table_N, a.convergence_N, a.t_end, a.relax_time = 1000, "1000,2000", 2.0, 2.0
    out = Path(a.output)
    out.mkdir(parents=True, exist_ok=True)
    store = out / "affine_table.json"
    results = json.loads(store.read_text()) if store.exists() else {}
    cases = [c for c in a.cases.split(",") if c]
    starts = [s for s in a.starts.split(",") if s]
    smoothings = [s for s in a.smoothing.split(",") if s]
    Ns = sorted(int(n) for n in a.convergence_N.split(",") if n)
    conv_cases = [c for c in a.convergence_cases.split(",") if c]
    for c in cases + conv_cases:
        if c not in SCENES:
            p.error(f"--cases: unknown case {c!r} (one of {', '.join(CASES)})")
    args = (a.t_end, a.dt, a.relax_time)
    # the small runs first: the table's N and the convergence's, in order of N
    jobs = [(c, s, h, a.table_N) for h in smoothings for s in starts for c in cases]
    jobs += [(c, "relaxed", "adaptive", N) for N in Ns for c in conv_cases]
    for case, start, smoothing, N in sorted(dict.fromkeys(jobs), key=lambda j: j[3]):
        measure(out, results, case, start, smoothing, N, *args)

    def got(case, start, smoothing, N):
        return results.get(f"{case}/{start}/{smoothing}/N{N}/dt{a.dt:g}/t{a.t_end:g}"
                           + ("" if ETA == 2.6 else f"/eta{ETA:g}"))

    print(f"\nN = {a.table_N}, Wendland C4, eta = {ETA:g}, dt = {a.dt:g}, t <= {a.t_end:g}; the largest relative "
          f"eigenvalue error of I(t) (spheroid: its rotation angle's error; tumbling: its principal axes)\n")
    columns = [(h, s) for h in smoothings for s in starts]
    head = {("adaptive", "raw"): "adaptive, raw lattice", ("adaptive", "relaxed"): "adaptive, relaxed",
            ("fixed", "raw"): f"fixed H = {fixed_h(load_scene('quadrupole').raw, a.table_N):.3f}, raw lattice",
            ("fixed", "relaxed"): "fixed, relaxed"}
    print("| case | " + " | ".join(head[c] for c in columns) + " |")
    print("| --- |" + " ---: |" * len(columns))
    for case in cases:
        print(f"| {ROW_NAMES[case]} | " + " | ".join(cell(got(case, s, h, a.table_N), case) for h, s in columns)
              + " |")
    if Ns:
        print("\nconvergence (relaxed start, adaptive h; order p of error ~ (N^(-1/3))^p)\n")
        print("| case | " + " | ".join(f"N = {N}" for N in Ns) + " | order p |")
        print("| --- |" + " ---: |" * (len(Ns) + 1))
        series = {}
        for case in conv_cases:
            points = [(got(case, "relaxed", "adaptive", N)["N"], got(case, "relaxed", "adaptive", N))
                      for N in Ns]
            series[f"{case}: eigenvalues of I(t)"] = [(n, e["max_eigenvalue_error"]) for n, e in points]
            order = convergence_order(*zip(*series[f"{case}: eigenvalues of I(t)"])) if len(Ns) > 1 else math.nan
            print(f"| {case} | " + " | ".join(cell(e, case) for _, e in points) + f" | {order:.2f} |")
            if case == "spheroid":
                rot = [(n, abs(e["rotation_error"])) for n, e in points if e["rotation_error"]]
                if len(rot) == len(Ns) > 1:
                    series["spheroid rotation angle |error|"] = rot
                    print("| spheroid rotation | " + " | ".join(f"{100 * r:.3g} %" for _, r in rot)
                          + f" | {convergence_order(*zip(*rot)):.2f} |")
        if a.plot:
            plot_convergence(a.plot, series, a.t_end)
    return results


if __name__ == "__main__":
    main()
