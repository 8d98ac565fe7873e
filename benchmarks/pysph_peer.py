"""A peer on the same problem: PySPH (pysph.readthedocs.io) running the sheet's Table 1
from toystar's own initial file, timed side by side with toystar, alternating processes.

    python benchmarks/pysph_peer.py [--pysph-python PYTHON] [--rounds 5] [--n 1000] [--t-end 20]

PySPH is optional: it runs only where it is installed, in this interpreter or in the one
--pysph-python names (PySPH 1.0b2 pins its own numpy: a virtual environment of its own
keeps toystar's). Without it the script says so and exits 0.

The PySPH version is the same algorithm, written with PySPH's own parts where it has
them: SummationDensity (eq. 1), P = K rho^(1+1/n) with c^2 = dP/drho, MomentumEquation
without artificial viscosity (eq. 2, the symmetric p/rho^2 form), the linear gravity
-lambda x as an equation of its own, PySPH's cubic spline with its h half toystar's
(PySPH's support is 2h, toystar's is h), and the leapfrog's kick-drift-kick with the
damping's exact exponential inside the half-kicks, as toystar does (a custom integrator
step). Both start from the same particle file; both end with an interior density error,
measured by toystar's own density_error against the analytic profile.

Each configuration runs once first (PySPH compiles its generated code, toystar loads
numba's cache), then once a round, alternating; the figure is the median of the rounds'
ratios of the time loops (PySPH's solver.solve() against toystar's summary
compute_seconds), with their spread. PySPH's configurations: serial, serial with its
neighbour list cached (--cache-nnps), and OpenMP with the cache beside toystar on its
default threads. Add "--omp passive" to set OMP_WAIT_POLICY=passive for both.
"""

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent

PYSPH_CHILD = r'''
import json, sys, time
from math import exp, sqrt
import numpy as np
from pysph.base.kernels import CubicSpline
from pysph.base.utils import get_particle_array_wcsph
from pysph.solver.application import Application
from pysph.solver.solver import Solver
from pysph.sph.basic_equations import SummationDensity
from pysph.sph.equation import Equation, Group
from pysph.sph.integrator import Integrator
from pysph.sph.integrator_step import IntegratorStep
from pysph.sph.wc.basic import MomentumEquation

cfg = json.loads(sys.argv[1])


class Polytrope(Equation):
    """P = K rho^gamma and c = sqrt(gamma P / rho)."""
    def __init__(self, dest, sources, K, gamma):
        self.K, self.gamma = K, gamma
        super().__init__(dest, sources)

    def post_loop(self, d_idx, d_rho, d_p, d_cs):
        d_p[d_idx] = self.K * pow(d_rho[d_idx], self.gamma)
        d_cs[d_idx] = sqrt(self.gamma * d_p[d_idx] / d_rho[d_idx])


class LinearGravity(Equation):
    """a += -lambda x (after the pressure force has been summed)."""
    def __init__(self, dest, sources, lam):
        self.lam = lam
        super().__init__(dest, sources)

    def post_loop(self, d_idx, d_x, d_y, d_z, d_au, d_av, d_aw):
        d_au[d_idx] -= self.lam * d_x[d_idx]
        d_av[d_idx] -= self.lam * d_y[d_idx]
        d_aw[d_idx] -= self.lam * d_z[d_idx]


class DampedKickDrift(IntegratorStep):
    """v <- decay v + weight a (the exact half-kick of v' = a - nu v), x += dt v; then
    the second half-kick (decay and weight are the particle array's constants)."""
    def stage1(self, d_idx, d_x, d_y, d_z, d_u, d_v, d_w, d_au, d_av, d_aw, d_decay, d_weight, dt):
        d_u[d_idx] = d_decay[0] * d_u[d_idx] + d_weight[0] * d_au[d_idx]
        d_v[d_idx] = d_decay[0] * d_v[d_idx] + d_weight[0] * d_av[d_idx]
        d_w[d_idx] = d_decay[0] * d_w[d_idx] + d_weight[0] * d_aw[d_idx]
        d_x[d_idx] += dt * d_u[d_idx]
        d_y[d_idx] += dt * d_v[d_idx]
        d_z[d_idx] += dt * d_w[d_idx]

    def stage2(self, d_idx, d_u, d_v, d_w, d_au, d_av, d_aw, d_decay, d_weight):
        d_u[d_idx] = d_decay[0] * d_u[d_idx] + d_weight[0] * d_au[d_idx]
        d_v[d_idx] = d_decay[0] * d_v[d_idx] + d_weight[0] * d_av[d_idx]
        d_w[d_idx] = d_decay[0] * d_w[d_idx] + d_weight[0] * d_aw[d_idx]


class KickDriftKick(Integrator):
    def one_timestep(self, t, dt):
        self.stage1()
        self.update_domain()
        self.do_post_stage(dt, 1)
        self.compute_accelerations()
        self.stage2()
        self.do_post_stage(dt, 2)


class ToyStar(Application):
    def create_particles(self):
        x, v, m = (np.load(cfg["particles"])[k] for k in ("x", "v", "m"))
        pa = get_particle_array_wcsph(name="fluid", x=x[:, 0], y=x[:, 1], z=x[:, 2], u=v[:, 0], v=v[:, 1],
                                      w=v[:, 2], m=m, h=np.full(len(m), 0.5 * cfg["h"]))
        half = 0.5 * cfg["dt"]
        nu = cfg["nu"]
        pa.add_constant("decay", [exp(-nu * half)])
        pa.add_constant("weight", [(1.0 - exp(-nu * half)) / nu if nu > 0 else half])
        return [pa]

    def create_solver(self):
        return Solver(kernel=CubicSpline(dim=3), dim=3, integrator=KickDriftKick(fluid=DampedKickDrift()),
                      dt=cfg["dt"], tf=cfg["t_end"], adaptive_timestep=False, pfreq=10 ** 9)

    def create_equations(self):
        return [Group(equations=[SummationDensity(dest="fluid", sources=["fluid"])]),
                Group(equations=[Polytrope(dest="fluid", sources=None, K=cfg["K"], gamma=cfg["gamma"])]),
                Group(equations=[MomentumEquation(dest="fluid", sources=["fluid"], c0=1.0, alpha=0.0, beta=0.0),
                                 LinearGravity(dest="fluid", sources=None, lam=cfg["lambda"])])]


app = ToyStar(fname="toystar_peer", output_dir=cfg["work"])
app.setup(["--disable-output", "-q", "-d", cfg["work"]] + cfg["args"])
t0 = time.perf_counter()
app.solver.solve(False)
loop = time.perf_counter() - t0
pa = app.particles[0]
np.savez(cfg["out"], x=np.stack([pa.x, pa.y, pa.z], 1), rho=pa.rho, m=pa.m)
print("JSON" + json.dumps({"seconds": loop}))
'''

TOYSTAR_CHILD = r'''
import json, sys, time
import toystar
cfg = json.loads(sys.argv[1])
r = toystar.run(cfg["scene"], outdir=cfg["out"], overwrite=True, plot=False)
print("JSON" + json.dumps({"seconds": r.summary["compute_seconds"], "rms": r.summary["density_rms_error"]}))
'''

# PySPH's command-line options of each configuration, and the toystar run it is timed
# against: one thread against a serial PySPH, toystar's default threads against OpenMP
CONFIGURATIONS = {
    "serial": (["--no-openmp"], "1 thread"),
    "serial, neighbour list cached": (["--no-openmp", "--cache-nnps"], "1 thread"),
    "OpenMP, neighbour list cached": (["--openmp", "--cache-nnps"], "default threads"),
}
TOYSTAR_THREADS = {"1 thread": {"NUMBA_NUM_THREADS": "1"}, "default threads": {}}


def child(python, code, cfg, env):
    # from a file, not -c: PySPH reads its equations' source (inspect) to generate its code
    script = Path(cfg["script"])
    script.write_text(code)
    out = subprocess.run([python, str(script), json.dumps(cfg)], capture_output=True, text=True, env=env)
    lines = [line for line in out.stdout.splitlines() if line.startswith("JSON")]
    if out.returncode != 0 or not lines:
        raise SystemExit(f"pysph_peer.py: a child process failed:\n{out.stderr[-3000:]}")
    return json.loads(lines[-1][4:])


def has_pysph(python):
    return subprocess.run([python, "-c", "import pysph"], capture_output=True).returncode == 0


def table1_scene(n, t_end, folder):
    from toystar.simulation.scene import load_scene

    raw = load_scene(str(ROOT / "params.toml")).raw
    return dict(raw, initial=dict(raw["initial"], N=n, file=str(folder / "particles.dat")),
                time=dict(raw["time"], t_end=t_end),
                output=dict(raw["output"], snapshot_interval=0.0, plot=False))


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--pysph-python", default=sys.executable, help="the interpreter that has PySPH (default: this one)")
    p.add_argument("--rounds", type=int, default=5)
    p.add_argument("--n", type=int, default=1000)
    p.add_argument("--t-end", type=float, default=20.0)
    p.add_argument("--omp", choices=("default", "passive"), default="default",
                   help="passive: OMP_WAIT_POLICY=passive for both codes")
    p.add_argument("--configurations", default=";".join(CONFIGURATIONS),
                   help=f"of: {'; '.join(CONFIGURATIONS)} (separated by ';')")
    a = p.parse_args(argv)
    if not has_pysph(a.pysph_python):
        print(f"pysph_peer.py: PySPH is not installed for {a.pysph_python}: no peer row "
              "(pip install pysph, or --pysph-python a Python that has it)")
        return None
    configurations = [c.strip() for c in a.configurations.split(";") if c.strip()]
    for c in configurations:
        if c not in CONFIGURATIONS:
            p.error(f"--configurations: unknown {c!r}")

    import numpy as np

    import toystar
    from toystar.analysis.diagnostics import density_error
    from toystar.io.particles import read_particles

    env = dict(os.environ, MPLBACKEND="Agg")
    if a.omp == "passive":
        env["OMP_WAIT_POLICY"] = "passive"
    with tempfile.TemporaryDirectory(prefix="toystar-peer-") as tmp:
        work = Path(tmp)
        scene = table1_scene(a.n, a.t_end, work)
        star, dt = scene["star"], scene["time"]["dt"]
        nu, h = scene["effects"]["damping"]["nu"], scene["effects"]["pressure"]["h"]
        # one step of toystar writes the particle file both codes start from, and gives
        # lambda, the analytic profile and the densities to compare PySPH's step with
        one = toystar.run(dict(scene, time=dict(scene["time"], t_end=dt)), outdir=work / "one-step",
                          overwrite=True, plot=False)
        one_step = toystar.load(work / "one-step" / "final.hdf5")
        profile = one_step.profile
        x, v, m = read_particles(work / "particles.dat")
        np.savez(work / "particles.npz", x=x, v=v, m=m)
        common = {"particles": str(work / "particles.npz"), "h": h, "K": star["K"], "gamma": 1.0 + 1.0 / star["n"],
                  "lambda": one.summary["lambda"], "nu": nu, "dt": dt, "work": str(work / "pysph"),
                  "out": str(work / "pysph.npz"), "script": str(work / "pysph_child.py")}
        toy_cfg = {"scene": scene, "out": str(work / "toystar"), "script": str(work / "toystar_child.py")}
        toy_env = dict(env, PYTHONPATH=str(ROOT))

        def pysph(args, t_end):
            """(time loop, final state) of one PySPH run."""
            seconds = child(a.pysph_python, PYSPH_CHILD, dict(common, args=args, t_end=t_end), env)["seconds"]
            return seconds, np.load(work / "pysph.npz")

        def pysph_run(name):
            seconds, d = pysph(CONFIGURATIONS[name][0], a.t_end)
            x = d["x"] - np.average(d["x"], axis=0, weights=d["m"])
            return seconds, density_error(x, d["m"], d["rho"], profile, 0.8 * star["R"])[0]

        def toystar_run(threads):
            t = child(sys.executable, TOYSTAR_CHILD, toy_cfg, dict(toy_env, **TOYSTAR_THREADS[threads]))
            return t["seconds"], t["rms"]

        # the same problem: after one step from the same file the densities agree
        agreement = float(np.max(np.abs(pysph(["--no-openmp"], dt)[1]["rho"] / one_step["Density"] - 1.0)))
        print(f"the same problem: after one step the densities of the two codes agree to {agreement:.1e} (relative)")
        print(f"Table 1, N = {a.n} to t = {a.t_end:g} (dt = {dt:g}), the same particle file; "
              f"{a.rounds} rounds, alternating{', OMP_WAIT_POLICY=passive' if a.omp == 'passive' else ''}")
        ours = sorted({CONFIGURATIONS[c][1] for c in configurations})
        for name in configurations:  # compiled, cached
            pysph_run(name)
        for threads in ours:
            toystar_run(threads)
        times = {name: [] for name in [*ours, *configurations]}
        errors = {}
        for _ in range(a.rounds):
            for name in [*ours, *configurations]:
                seconds, errors[name] = toystar_run(name) if name in ours else pysph_run(name)
                times[name].append(seconds)
    rows = {}
    for threads in ours:
        rows[f"toystar, {threads}"] = {"median_seconds": statistics.median(times[threads]), "rms": errors[threads]}
        print(f"  toystar, {threads:32s} time loop median {statistics.median(times[threads]):.3f} s, "
              f"interior rms {100 * errors[threads]:.2f} %")
    for name in configurations:
        against = CONFIGURATIONS[name][1]
        ratios = sorted(t / b for t, b in zip(times[name], times[against]))
        row = rows[f"PySPH, {name}"] = {"median_seconds": statistics.median(times[name]),
                                        "ratio": statistics.median(ratios), "ratio_range": [ratios[0], ratios[-1]],
                                        "against": f"toystar, {against}", "rms": errors[name]}
        print(f"  PySPH, {name:33s} time loop median {row['median_seconds']:.3f} s, "
              f"{row['ratio']:.2f}x toystar's on {against} ({ratios[0]:.2f}-{ratios[-1]:.2f}), "
              f"interior rms {100 * errors[name]:.2f} %")
    results = {"one_step_density_agreement": agreement, "rows": rows}
    return results


if __name__ == "__main__":
    main()
