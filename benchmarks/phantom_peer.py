"""A peer on the same problem: Phantom (Price et al. 2018, Fortran and OpenMP) running
the sheet's toy star from toystar's own particle file, with toystar's adaptive h,
timed side by side with toystar, alternating processes.

    python benchmarks/phantom_peer.py --phantom-src DIR [--rounds 3] [--sizes 1000,10000]
        [--t-end 20,2] [--threads 1,2] [--phantom-cache DIR]

Phantom is optional: the row runs only when it is given a Phantom source tree
(--phantom-src) and gfortran is on PATH; without them the script says so in one line
and exits 0. The tree is never changed: phantom_build.py builds a scratch copy with
toystar's changes and its own setup, and caches the build (a second run does not
rebuild).

The same problem: P = K rho^gamma (Phantom's ieos = 2), the sheet's a = -lambda x with
phi = lambda r^2 / 2, damping -nu v (idamp = 1), no artificial viscosity, dt = 0.01
fixed (dtmax, with C_cour = C_force = 1), and the smoothing lengths of toystar's
adaptive h: toystar's support H_i = eta (m_i/rho_i)^(1/3) is Phantom's 2h, so
hfact = eta / 2. Phantom has no fixed-h mode, so this row compares toystar's adaptive
h, not the sheet's h = 0.2. Before timing, each N checks that it is the same problem:
the densities at t = 0 agree to the precision of Phantom's dumps (h is stored in
single precision: ~2e-7 relative), and the total energy agrees over the run.

Times: Phantom's wall time (the process, from its dump of the initial particles to
its last dump) over toystar's time loop (the run's summary compute_seconds), on the
same threads (OMP_NUM_THREADS, toystar's threads), each configuration once first and
then once a round, alternating; the figure is the median of the rounds' ratios.
"""

import argparse
import json
import os
import shutil
import statistics
import subprocess
import tempfile
import time
from pathlib import Path

from checkout_runs import json_child
from phantom_build import BuildError, build, check_phantom_tree

ROOT = Path(__file__).resolve().parent.parent
TOLERANCES = {
    "phantom_h_solves_toystar_density": 1e-6,  # the dumps' single-precision h: 3 x 6e-8 in rho
    "density_agreement_t0": 1e-3,  # toystar's h stops at |dH/H| < 1e-4
    # of |E(0)|: the oscillations of the two runs drift apart over time (h solved to
    # round-off in Phantom's check run, to 1e-4 in toystar's; two integrators): measured
    # 1.8e-3 at N = 1000 to t = 20, where the total energy agreed to 6.5e-5
    "mechanical_energy_agreement": 1e-2,
    "total_energy_agreement": 1e-3,  # at t = 0 and t_end
}

TOYSTAR_CHILD = r'''
import json
import toystar
cfg = json.loads(%r)
r = toystar.run(cfg["scene"], outdir=cfg["out"], overwrite=True, plot=False, threads=cfg["threads"])
print("JSON" + json.dumps({"seconds": r.summary["compute_seconds"]}))
'''


def unavailable(phantom_src):
    """Why the row cannot run (one line), or None."""
    if not phantom_src:
        return "no Phantom source tree given (--phantom-src DIR): no Phantom row"
    if shutil.which("gfortran") is None:
        return "gfortran is not on PATH (Debian: apt-get install gfortran): no Phantom row"
    return None


def scene_for(n, t_end, folder, snapshot_interval=0.0, dt=None):
    """Table 1 at N particles to t_end with toystar's adaptive h (and another dt)."""
    from toystar.simulation.scene import load_scene

    raw = load_scene(str(ROOT / "params.toml")).raw
    return dict(raw, initial=dict(raw["initial"], N=n, file=str(folder / "particles.dat")),
                time=dict(raw["time"], t_end=t_end, dt=dt or raw["time"]["dt"]),
                effects=dict(raw["effects"], pressure=dict(raw["effects"]["pressure"], h="adaptive")),
                output=dict(raw["output"], snapshot_interval=snapshot_interval, plot=False))


class PhantomRun:
    """Phantom's setup of one problem (phantomsetup, once), and its runs, each in a
    fresh folder from the same initial dump and .in file."""

    def __init__(self, bindir, work, particles, star, eta, nu, dt, t_end, lam, n):
        self.bindir, self.work, self.lam = Path(bindir), Path(work), lam
        self.setup = self.work / "setup"
        self.setup.mkdir(parents=True)
        (self.setup / "toystar_peer.setup").write_text(
            f"{particles}\n{star['K']!r}\n{1.0 + 1.0 / star['n']!r}\n{eta / 2.0!r}\n{nu!r}\n{dt!r}\n{t_end!r}\n")
        self._call([self.bindir / "phantomsetup", "toy", f"--maxp={n + 1}"], self.setup, {})
        self.runs = 0

    def _call(self, argv, cwd, env):
        out = subprocess.run([str(a) for a in argv], cwd=cwd, capture_output=True, text=True,
                             env=dict(os.environ, TOYSTAR_LAMBDA=repr(self.lam), **env))
        if out.returncode != 0 or "FATAL" in out.stdout:
            raise SystemExit(f"phantom_peer.py: {Path(argv[0]).name} failed in {cwd}:\n"
                             f"{(out.stdout + out.stderr)[-3000:]}")
        return out

    def run(self, threads, tolh=None):
        """(wall seconds, the run's folder); tolh: Phantom's tolerance on h instead of
        its default 1e-4 (toystar's too)."""
        self.runs += 1
        folder = self.work / f"run{self.runs}"
        folder.mkdir()
        shutil.copy(self.setup / "toy_00000.tmp", folder / "toy_00000.tmp")
        lines = (self.setup / "toy.in").read_text().splitlines(keepends=True)
        if tolh is not None:
            (k,) = [k for k, line in enumerate(lines) if line.split("=")[0].strip() == "tolh"]
            lines[k] = f"tolh = {tolh!r}\n"
        (folder / "toy.in").write_text("".join(lines))
        t0 = time.perf_counter()
        self._call([self.bindir / "phantom", "toy.in"], folder, {"OMP_NUM_THREADS": str(threads)})
        return time.perf_counter() - t0, folder

    def particles(self, folder, dump):
        """(time, x y z vx vy vz h rho per particle) of a dump, via toystar's reader."""
        import numpy as np

        self._call([self.bindir / "phantomanalysis", dump], folder, {})
        path = folder / f"{dump}.toystar"
        return float(path.read_text().split("\n", 1)[0]), np.loadtxt(path, skiprows=1)

    @staticmethod
    def mechanical_energies(folder):
        """{t: kinetic + potential energy} from the run's .ev file (a build without the
        energy equation reports no thermal energy: its etot is ekin + epot)."""
        import numpy as np

        ev = folder / "toy01.ev"
        names = [part.split("]")[0].split()[-1] for part in ev.read_text().split("\n", 1)[0].split("[")[1:]]
        rows = np.loadtxt(ev, ndmin=2)
        e = rows[:, names.index("ekin")] + rows[:, names.index("epot")]
        return {round(float(t), 9): float(v) for t, v in zip(rows[:, 0], e)}


def toystar_energies(outdir):
    """{t: (kinetic + potential, total)} from a run's diagnostics."""
    from toystar.io.diagnostics_file import read_columns

    c = read_columns(Path(outdir) / "diagnostics.csv")
    return {round(float(t), 9): (float(k + p), float(e))
            for t, k, p, e in zip(c["t"], c["E_kinetic"], c["E_potential"], c["E_total"])}


def internal_energy(rho, m, K, gamma):
    """sum m K rho^(gamma-1) / (gamma-1), the polytrope's thermal energy."""
    return float((m * K * rho ** (gamma - 1.0)).sum() / (gamma - 1.0))


def same_problem(n, t_end, work, bindir, say, dt=None):
    """Toystar's run with snapshots at 0 and t_end, and Phantom's run from its particle
    file: the agreement at t = 0 and over time; returns (figures, the PhantomRun)."""
    import numpy as np

    import toystar
    from toystar.io.particles import read_particles
    from toystar.physics import CUBIC_SPLINE
    from toystar.physics.reference import density_all_pairs

    scene = scene_for(n, t_end, work, snapshot_interval=t_end, dt=dt)
    result = toystar.run(scene, outdir=work / "toystar-check", overwrite=True, plot=False)
    snaps = [toystar.load(f) for f in sorted((work / "toystar-check").glob("snapshot_*.hdf5"))]
    pressure, star = scene["effects"]["pressure"], scene["star"]
    eta, gamma = pressure.get("eta", 2.2), 1.0 + 1.0 / star["n"]
    phantom = PhantomRun(bindir, work / "phantom", work / "particles.dat", star, eta,
                         scene["effects"]["damping"]["nu"], scene["time"]["dt"], t_end, result.summary["lambda"], n)
    # h solved to round-off here, to see that the equation is toystar's; the timed runs
    # stop at Phantom's default, as toystar's do
    _, folder = phantom.run(1, tolh=1e-12)
    t0, p = phantom.particles(folder, "toy_00000")
    t1, p1 = phantom.particles(folder, sorted(f.name for f in folder.glob("toy_0*") if "." not in f.name)[-1])
    if (t0, snaps[0].time) != (0.0, 0.0) or abs(t1 - t_end) > 1e-9 or abs(snaps[-1].time - t_end) > 1e-9:
        raise SystemExit(f"phantom_peer.py: the dumps are not at t = 0 and {t_end:g} (Phantom {t0}, {t1}; "
                         f"toystar {snaps[0].time}, {snaps[-1].time})")
    x, _, m = read_particles(work / "particles.dat")
    moved = float(np.max(np.abs(p[:, :3] - x)))
    if moved > 1e-12:
        raise SystemExit(f"phantom_peer.py: Phantom's particles are not the file's at t = 0 (moved {moved:.1e})")
    figures = {"N": n, "t_end": t_end, "dt": scene["time"]["dt"]}
    if n <= 20_000:  # an O(N^2) sum
        # Phantom's h solves toystar's equation: toystar's density sum at H = 2h is m (eta/H)^3
        H, rho_sum = 2.0 * p[:, 6], np.empty(n)
        density_all_pairs(x, m, H, CUBIC_SPLINE, rho_sum)
        figures["phantom_h_solves_toystar_density"] = float(np.max(np.abs(rho_sum / (m * (eta / H) ** 3) - 1.0)))
    # and the densities themselves, to toystar's stopping test (|dH/H| < 1e-4: 3e-4 in rho)
    order = np.argsort(snaps[0]["ParticleIDs"])  # toystar's ids number the file's lines
    figures["density_agreement_t0"] = float(np.max(np.abs(p[:, 7] / snaps[0]["Density"][order] - 1.0)))
    ours, theirs = toystar_energies(work / "toystar-check"), phantom.mechanical_energies(folder)
    common = sorted(set(ours) & set(theirs))
    e0 = abs(ours[0.0][1])
    figures["mechanical_energy_agreement"] = max(abs(theirs[t] - ours[t][0]) for t in common) / e0
    # the total energy at t = 0 and t_end, the thermal part from the dumps' densities
    figures["total_energy_agreement"] = max(
        abs(theirs[t] + internal_energy(d[:, 7], m, star["K"], gamma) - ours[t][1]) / e0
        for t, d in ((0.0, p), (round(t_end, 9), p1)))
    figures.update(energy_times_compared=len(common), phantom_steps=len(theirs) - 1,
                   toystar_steps=result.summary["steps"])
    solves = figures.get("phantom_h_solves_toystar_density")
    say(f"  N = {n}: at t = 0 "
        + (f"Phantom's h solves toystar's density equation to {solves:.1e}, " if solves is not None else "")
        + f"the densities agree to {figures['density_agreement_t0']:.1e}; kinetic + potential energy agrees "
        f"to {figures['mechanical_energy_agreement']:.1e} of |E(0)| over {len(common)} times to t = {t_end:g}, "
        f"the total energy to {figures['total_energy_agreement']:.1e}; steps: Phantom "
        f"{figures['phantom_steps']}, toystar {figures['toystar_steps']}")
    bad = [f"{k} {figures[k]:.1e} (tolerance {tol:g})" for k, tol in TOLERANCES.items()
           if figures.get(k, 0.0) > tol]
    if bad or figures["phantom_steps"] != figures["toystar_steps"]:
        raise SystemExit(f"phantom_peer.py: not the same problem at N = {n}: {', '.join(bad) or 'the steps differ'}")
    return figures, phantom


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--phantom-src", metavar="DIR", help="a Phantom source tree (it is copied, never changed)")
    p.add_argument("--phantom-cache", metavar="DIR", help="the private folder of the cached builds "
                   "(default $XDG_CACHE_HOME/toystar-phantom)")
    p.add_argument("--rounds", type=int, default=3)
    p.add_argument("--sizes", default="1000,10000", help="comma-separated N (default 1000,10000)")
    p.add_argument("--t-end", default="20,2", help="t_end of each N, comma-separated (default 20,2)")
    p.add_argument("--threads", default="1,2", help="comma-separated thread counts (default 1,2)")
    p.add_argument("--dt", type=float, help="the time step instead of Table 1's 0.01 (beyond toystar's "
                   "stability estimate at N = 1e5 the two codes' energies part)")
    p.add_argument("--check-only", action="store_true", help="only the same-problem checks, no timing")
    a = p.parse_args(argv)
    why = unavailable(a.phantom_src)
    if why:
        print(f"phantom_peer.py: {why}")
        return None
    bad = check_phantom_tree(a.phantom_src)
    if bad:
        raise SystemExit(f"phantom_peer.py: --phantom-src: {bad}")
    sizes = [int(float(s)) for s in a.sizes.split(",")]
    ends = [float(s) for s in a.t_end.split(",")]
    threads = [int(s) for s in a.threads.split(",")]
    if len(ends) != len(sizes):
        p.error("--t-end: one value for each of --sizes")
    try:
        bindir = build(a.phantom_src, a.phantom_cache)
    except BuildError as exc:
        raise SystemExit(f"phantom_peer.py: {exc}") from None
    say = print
    env = {"MPLBACKEND": "Agg"}
    results = {"phantom_src": str(Path(a.phantom_src).resolve()), "rounds": a.rounds, "rows": [], "checks": []}
    say(f"Phantom from {a.phantom_src} (built in {bindir}); Table 1 with toystar's adaptive h; "
        f"{a.rounds} rounds, alternating")
    for n, t_end in zip(sizes, ends):
        with tempfile.TemporaryDirectory(prefix="toystar-phantom-") as tmp:
            work = Path(tmp)
            figures, phantom = same_problem(n, t_end, work, bindir, say, a.dt)
            results["checks"].append(figures)
            if a.check_only:
                continue
            scene = scene_for(n, t_end, work, dt=a.dt)

            def toystar_run(k, scene=scene, out=str(work / "toystar")):
                cfg = {"scene": scene, "out": out, "threads": k}
                return json_child(TOYSTAR_CHILD % json.dumps(cfg), ROOT, env, who="phantom_peer.py")["seconds"]

            for k in threads:  # once first: numba's cache loaded, the files read
                toystar_run(k)
                phantom.run(k)
            times = {(code, k): [] for code in ("toystar", "phantom") for k in threads}
            for _ in range(a.rounds):
                for k in threads:
                    times["toystar", k].append(toystar_run(k))
                    times["phantom", k].append(phantom.run(k)[0])
            for k in threads:
                ratios = sorted(ph / ts for ph, ts in zip(times["phantom", k], times["toystar", k]))
                row = {"N": n, "t_end": t_end, "dt": scene["time"]["dt"], "threads": k,
                       "toystar_loop_median_s": statistics.median(times["toystar", k]),
                       "phantom_wall_median_s": statistics.median(times["phantom", k]),
                       "ratio": statistics.median(ratios), "ratio_range": [ratios[0], ratios[-1]]}
                results["rows"].append(row)
                say(f"  N = {n:>6} to t = {t_end:g}, {k} thread{'s' if k > 1 else ' '}: Phantom "
                    f"{row['phantom_wall_median_s']:.3f} s, toystar's loop {row['toystar_loop_median_s']:.3f} s: "
                    f"Phantom/toystar {row['ratio']:.2f}x ({ratios[0]:.2f}-{ratios[-1]:.2f})")
    return results


if __name__ == "__main__":
    main()
