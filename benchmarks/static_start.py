"""Why the static star from the raw lattice moves (docs/accuracy.md, "The static star from
the raw lattice"): the undeformed affine star (A = I, at rest; Wendland C4, adaptive h,
nu = 0) on the stretch-mapped fcc lattice, taken apart at its first force and, with
--run, over a run.

    python benchmarks/static_start.py --N 1000,2000,4000,8000,16000,32000   # the first force
    python benchmarks/static_start.py --N 4000,16000 --eta 3.2
    python benchmarks/static_start.py --N 4000,16000 --lattice rank           # another fcc mapping
    python benchmarks/static_start.py --N 16000 --run --t-end 4              # and a run to t = 4
    python benchmarks/static_start.py --N 16000 --run --t-end 4 --dt 0.0025
    python benchmarks/static_start.py --N 16000 --run --t-end 4 --stretch 1.00073

The first force gives the breathing mode's drive, the virial imbalance
q = sum m x.a / (lambda sum m |x|^2) (a the whole acceleration, pressure and gravity: 0 in
SPH's own equilibrium), split by radius; the SPH density's mean bias against the analytic
profile inside 0.8 R (a fraction of the central density); and, for the kernel and eta,
the offset of the infinite fcc lattice's SPH density from its true density
(H = eta (m/rho)^(1/3) solved on the lattice), the part of the bias no N removes.

For the breathing mode A = a I the ODE is a'' = lambda (a^(2 - 3 gamma) - a): started at
rest with a'' = q lambda, a rings about 1 + q/(3 gamma - 1) with omega^2 = (3 gamma - 1)
lambda (period 1.98 for gamma = 2), so tr I swings between 0 and about 4 q/5 (gamma = 2).
--run runs the star to --t-end and prints the largest eigenvalue error of I(t) against the
static ODE, and tr I(t)/tr I(0) - 1's range; --stretch scales the lattice by a factor
(the stretch that cancels q is 1 + q/5 to first order).
"""

import argparse
import sys
import tempfile
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

import toystar  # noqa: E402
from toystar.analysis.affine import compare_affine, moments_history  # noqa: E402
from toystar.effects import build_effects  # noqa: E402
from toystar.effects.system import System  # noqa: E402
from toystar.io.diagnostics_file import read_columns  # noqa: E402
from toystar.physics import KERNELS  # noqa: E402
from toystar.physics.kernels import kernel_w  # noqa: E402
from toystar.physics.polytrope import analytic_density  # noqa: E402
from toystar.physics.sampling import fcc_ball, profile_radius  # noqa: E402
from toystar.simulation.affine_start import scene_lambda  # noqa: E402
from toystar.simulation.initial import make_initial_state, scene_profile  # noqa: E402
from toystar.simulation.scene import load_scene, parse_scene  # noqa: E402

IDENTITY = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]
EDGES = (0.0, 0.3, 0.5, 0.6, 0.7, 0.8, np.inf)  # r/R of the radial split


def static_scene(N, eta, kernel, t_end=1.0, dt=0.005, stretch=1.0):
    """The quadrupole scene's star undeformed (A = I) at N, with eta, the kernel, t_end, dt, stretch."""
    raw = load_scene("quadrupole").raw
    pressure = dict(raw["effects"]["pressure"], eta=eta, kernel=kernel)
    return dict(raw, initial=dict(raw["initial"], N=N, deform=IDENTITY, stretch=stretch),
                effects=dict(raw["effects"], pressure=pressure), time=dict(raw["time"], t_end=t_end, dt=dt),
                output=dict(raw["output"], snapshot_interval=0.0, plot=False))


def rank_lattice(x):
    """The same fcc points stretch-mapped by their rank instead: the k-th nearest the
    centre (ties in a fixed order) takes the mass fraction u = (k + 1/2)/N, the count a
    lattice holds rather than toystar's continuous (r/r_N)^3 (physics.sampling)."""
    N = len(x)
    profile = scene_profile(load_scene("quadrupole"))
    p, r = fcc_ball(N)
    u = np.empty(N)
    u[np.argsort(r, kind="stable")] = (np.arange(N) + 0.5) / N
    return p * np.divide(profile_radius(u, profile), r, out=np.zeros(N), where=r > 0.0)[:, None]


def first_force(N, eta, kernel, lattice="toystar"):
    """(q, q by radius, density bias) of the first force on the static star at N."""
    scene = parse_scene(static_scene(N, eta, kernel), "static_start")
    state = make_initial_state(scene)
    if lattice == "rank":
        state.x[:] = rank_lattice(state.x)
    system = System(build_effects(scene.effects, scene.star))
    system.prepare(state)
    system.accelerate(state)
    star = scene.star
    xi = state.x - np.average(state.x, axis=0, weights=state.m)
    r = np.sqrt(np.sum(xi * xi, axis=1))
    virial = state.m * np.sum(xi * state.a, axis=1) / np.sum(state.m * scene_lambda(scene) * r * r)
    split = [float(np.sum(virial[(r >= lo * star["R"]) & (r < hi * star["R"])])) for lo, hi in zip(EDGES, EDGES[1:])]
    rho_a = analytic_density(r, star["M"], star["R"], star["K"], star["n"])
    rho_c = float(analytic_density(np.zeros(1), star["M"], star["R"], star["K"], star["n"])[0])
    inner = r < 0.8 * star["R"]
    bias = float(np.mean(state.fields["density"][inner] - rho_a[inner]) / rho_c)
    return float(np.sum(virial)), split, bias


def fcc_offset(eta, kernel):
    """The infinite fcc lattice's SPH density over its true density, minus one, with
    H = eta (m/rho)^(1/3) solved on it (a point per volume 2, m = 1)."""
    g = np.arange(-int(eta) - 4, int(eta) + 5)
    i, j, k = np.meshgrid(g, g, g, indexing="ij")
    even = (i + j + k) % 2 == 0
    r = np.sqrt(i[even] ** 2 + j[even] ** 2 + k[even] ** 2).astype(np.float64)
    rho = 0.5
    for _ in range(100):
        H = eta * rho ** (-1.0 / 3.0)
        rho = sum(kernel_w(float(x), H, KERNELS[kernel]) for x in r[r < H])
    return rho / 0.5 - 1.0


def run(N, eta, kernel, t_end, dt, stretch, threads):
    """(largest eigenvalue error against the static ODE, min and max of tr I/tr I(0) - 1, loop seconds)."""
    scene = static_scene(N, eta, kernel, t_end, dt, stretch)
    with tempfile.TemporaryDirectory(prefix="static-start-") as tmp:
        s = toystar.run(scene, outdir=Path(tmp) / "run", threads=threads).summary
        t, I, L = moments_history(read_columns(Path(tmp) / "run" / "diagnostics.csv"))
    done = compare_affine(t, I, L, scene["star"]["M"], np.eye(3), np.zeros((3, 3)), s["lambda"], 2.0)
    trace = np.trace(I, axis1=1, axis2=2) / np.trace(I[0]) - 1.0
    return done.max_eigenvalue_error, float(trace.min()), float(trace.max()), s["compute_seconds"]


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0],
                                formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--N", default="1000,4000,16000", help="particle numbers (default 1000,4000,16000)")
    p.add_argument("--eta", type=float, default=2.6)
    p.add_argument("--kernel", default="wendland_c4", choices=tuple(KERNELS))
    p.add_argument("--lattice", choices=("toystar", "rank"), default="toystar",
                   help="of the first force: toystar's, or the fcc points mapped by their rank (rank_lattice)")
    p.add_argument("--run", action="store_true", help="also run the star to --t-end (toystar's lattice)")
    p.add_argument("--t-end", type=float, default=4.0)
    p.add_argument("--dt", type=float, default=0.005)
    p.add_argument("--stretch", type=float, default=1.0, help="of the lattice, in the run (default 1)")
    p.add_argument("--threads", type=int, default=1)
    a = p.parse_args(argv)
    print(f"{a.kernel}, eta = {a.eta:g}: the infinite fcc lattice's SPH density is "
          f"{100 * fcc_offset(a.eta, a.kernel):+.3f} % off its true density")
    print("radial split of q by r/R in " + ", ".join(f"[{lo:g}, {hi:g})" for lo, hi in zip(EDGES, EDGES[1:])))
    for N in sorted(int(n) for n in a.N.split(",") if n):
        q, split, bias = first_force(N, a.eta, a.kernel, a.lattice)
        print(f"N = {N}: q = {100 * q:+.3f} % (" + " ".join(f"{100 * v:+.3f}" for v in split)
              + f"), density bias inside 0.8 R {100 * bias:+.3f} % of rho_c", flush=True)
        if a.run:
            err, lo, hi, seconds = run(N, a.eta, a.kernel, a.t_end, a.dt, a.stretch, a.threads)
            print(f"  run to t = {a.t_end:g}, dt = {a.dt:g}, stretch {a.stretch:g}: largest eigenvalue error "
                  f"{100 * err:.3g} %, tr I/tr I(0) - 1 within {100 * lo:+.3f} % to {100 * hi:+.3f} % "
                  f"(loop {seconds:.0f} s)", flush=True)


if __name__ == "__main__":
    main()
