"""The bench's measurements (``benchmarks/bench.py`` runs them and prints the table):
each function times one figure and returns its raw timings, as the JSON holds them.

Run as a script only by :func:`peak_memory`, for the child whose peak RSS it reads:
``python benchmarks/bench_measurements.py --rss-child N STEPS``.
"""

import json
import os
import platform
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

# numpy, numba and toystar are imported inside the functions that use them

def scaled_h(n):
    """h = 0.2 (1000/N)^(1/3): the neighbour count stays that of the production run."""
    return 0.2 * (1000.0 / n) ** (1.0 / 3.0)


def _table_1():
    from toystar.simulation.scene import table_1
    return table_1()


def bench_scene(n=1000, h=0.2, t_end=20.0, neighbours="verlet", snapshot_interval=1.0, outdir="output"):
    scene = _table_1()
    scene["initial"] = {"N": n, "seed": 42}  # the mk_ini ball, generated in memory
    scene["time"]["t_end"] = t_end
    scene["output"].update(dir=str(outdir), snapshot_interval=snapshot_interval, plot=False)
    scene["effects"]["pressure"].update(h=h, neighbours=neighbours)
    return scene


def _stats(times):
    import numpy as np
    return {"median": float(np.median(times)), "best": float(np.min(times)),
            "repeats": len(times), "all": [float(t) for t in times]}


def _median_split(splits):
    """Each part of the runs' time splits (summary.json time_split), median over the runs."""
    import numpy as np
    return {what: float(np.median([split[what] for split in splits])) for what in splits[0]}


def _pressure_floor(state, steps, repeats=200):
    """`steps` times one pressure force evaluation (eq. 1, EOS, eq. 2) at the run's final
    state on a list without skin (only the neighbours within h) that is never rebuilt:
    what the production run would cost with free list builds, outputs and integrator."""
    import numpy as np

    from toystar.effects import build_effects
    from toystar.effects.system import System
    from toystar.state import State
    table_1 = _table_1()
    system = System(build_effects({"pressure": {**table_1["effects"]["pressure"], "neighbours": "verlet",
                                                "skin": 0.0}}, table_1["star"]))
    probe = State(x=state.x.copy(), v=state.v.copy(), m=state.m, ids=state.ids, h=state.h)
    system.accelerate(probe)
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        system.accelerate(probe)
        times.append(time.perf_counter() - t0)
    return {"seconds": steps * float(np.median(times)), "entries_per_particle": system.scheme.verlet.entries / state.n}


def baseline(steps, repeats):
    """The honest baseline (benchmarks/baseline.py) on the production run's initial state:
    `steps` leapfrog steps, best of `repeats` after a warm-up, and the interior density
    error it ends with (after 2000 steps: the production run's figure)."""
    import tomllib

    from baseline import production_run

    from toystar.analysis.diagnostics import density_error
    from toystar.simulation.initial import make_initial_state
    from toystar.simulation.scene import dump_toml, parse_scene
    scene = parse_scene(tomllib.loads(dump_toml(bench_scene())), "<bench>")
    state = make_initial_state(scene)
    from toystar.physics.polytrope import ToyStarProfile, linear_gravity_constant
    star, pressure = scene.star, scene.effects["pressure"]
    lam = linear_gravity_constant(star["M"], star["R"], star["K"], star["n"])  # lambda = "auto"
    args = (state.x, state.v, state.m, pressure["h"], scene.star["K"], lam, scene.effects["damping"]["nu"],
            scene.time["dt"])
    production_run(*args, 2)  # compiles or loads the loops
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        x, _, rho = production_run(*args, steps)
        times.append(time.perf_counter() - t0)
    profile = ToyStarProfile(star, lam)
    rms, _ = density_error(x, state.m, rho, profile, 0.8 * star["R"])
    return {**_stats(times), "steps": steps, "density_rms_error": rms}


def production(workdir, repeats, baseline_steps, t_end=20.0):
    """The production run warm (compute as the run reports it) and the honest baseline
    in the same process."""
    from toystar.simulation.driver import run_scene
    out = Path(workdir) / "production"
    run_scene(bench_scene(outdir=out, t_end=t_end), overwrite=True)  # compiles or loads every kernel
    results = [run_scene(bench_scene(outdir=out, t_end=t_end), overwrite=True) for _ in range(repeats)]
    runs = [result.summary for result in results]
    fast = _stats([s["compute_seconds"] for s in runs])
    fast.update(steps=runs[0]["steps"], density_rms_error=runs[0]["density_rms_error"],
                neighbour_list_builds=runs[0]["neighbour_list_builds"], pair_evaluations=runs[0]["pair_evaluations"],
                time_split=_median_split([s["time_split"] for s in runs]),
                floor=_pressure_floor(results[-1].state, runs[0]["steps"]))
    base = baseline(baseline_steps, 1 if baseline_steps < fast["steps"] else 2)
    # the baseline costs the same every step: a shortened run scales to the run's steps
    base_seconds = base["best"] * fast["steps"] / base["steps"]
    return {"fast": fast, "baseline": {**base, "seconds": base_seconds}, "speedup": base_seconds / fast["median"]}


def adaptive_cost(workdir, repeats, t_end=20.0):
    """What adaptive smoothing lengths cost (issue 13): the production run with h = 0.2
    and with h = "adaptive" (eta = 2.2), alternating in this process, warm; the time
    loops' medians and bests, the interior density errors, and the ratio: the median
    of each round's adaptive/fixed pair (the two runs of a round are seconds apart,
    so the VM's drift, which moved the fixed run's time by up to 1.8x within a minute
    here, cancels in it)."""
    from toystar.simulation.driver import run_scene
    runs = {"fixed": [], "adaptive": []}
    for k in range(repeats + 1):  # the first round compiles or loads the loops
        for label, h in (("fixed", 0.2), ("adaptive", "adaptive")):
            scene = bench_scene(outdir=Path(workdir) / f"adaptive-cost-{label}", t_end=t_end)
            scene["effects"]["pressure"]["h"] = h
            summary = run_scene(scene, overwrite=True).summary
            if k:
                runs[label].append(summary)
    out = {label: {**_stats([s["compute_seconds"] for s in rs]), "density_rms_error": rs[0]["density_rms_error"],
                   "time_split": _median_split([s["time_split"] for s in rs])} for label, rs in runs.items()}
    import numpy as np
    pairs = [a / f for a, f in zip(out["adaptive"]["all"], out["fixed"]["all"])]
    out["ratio"] = float(np.median(pairs))
    out["ratio_of_medians"] = out["adaptive"]["median"] / out["fixed"]["median"]
    return out


def loaded_machine(workdir, rounds, t_end=4.0):
    """The production run (to `t_end`) beside one busy process per core (busy.py, killed
    at the end, also on an error or Ctrl-C): the default thread count, which follows the
    load (simulation/runtime.py), against one thread, alternating in this process,
    warm; the ratio is the median of the rounds' default/one-thread pairs."""
    import numpy as np
    from busy import busy_cores

    from toystar.simulation.driver import run_scene
    from toystar.simulation.runtime import numba_threads

    def once(threads):
        with numba_threads(threads):
            scene = bench_scene(outdir=Path(workdir) / "loaded-machine", t_end=t_end)
            return run_scene(scene, overwrite=True).summary["compute_seconds"]

    once(None)  # compiles or loads the loops, before the load starts
    times = {"default": [], "one thread": []}
    with busy_cores() as procs:
        for _ in range(rounds):
            times["default"].append(once(None))
            times["one thread"].append(once(1))
    out = {label: _stats(ts) for label, ts in times.items()}
    out["ratio"] = float(np.median([d / o for d, o in zip(times["default"], times["one thread"])]))
    out.update(t_end=t_end, busy_processes=len(procs), busy_left_running=sum(p.poll() is None for p in procs))
    return out


def scaling(n, steps):
    """The Table-1 physics at N particles, h scaled, from the mk_ini ball.

    With skin 0 (what the "auto" skin picks for N >= 1e5 here: the ball's particles
    cross a fifth of h per step at dt = 0.01) every step rebuilds the list, so each N
    is timed the same way: `steps` leapfrog steps after a warm-up step (median), one
    force evaluation on the list as it stands (the step without the rebuild), and
    one list build.
    """
    import tomllib

    import numpy as np

    from toystar.neighbours.verlet import count_pairs_within
    from toystar.simulation.initial import make_initial_state
    from toystar.simulation.run import Run
    from toystar.simulation.scene import dump_toml, parse_scene
    h = scaled_h(n)
    raw = bench_scene(n=n, h=h)
    raw["effects"]["pressure"]["skin"] = 0.0
    scene = parse_scene(tomllib.loads(dump_toml(raw)), "<bench>")
    state = make_initial_state(scene)
    run = Run(scene, "", tempfile.gettempdir())
    system, integrate, dt = run.system, run.integrator, scene.time["dt"]
    nl = system.scheme.verlet
    system.prepare(state)
    system.accelerate(state)
    integrate(state, system, dt)  # warm-up: caches warm
    state.step += 1
    times, builds0 = [], nl.builds
    for _ in range(steps):
        t0 = time.perf_counter()
        integrate(state, system, dt)
        times.append(time.perf_counter() - t0)
        state.step += 1
    rebuilds = nl.builds - builds0
    forces = []
    for _ in range(steps):  # the positions have not moved: no rebuild
        t0 = time.perf_counter()
        system.accelerate(state)
        forces.append(time.perf_counter() - t0)
    assert nl.builds == builds0 + rebuilds
    builds = []
    for _ in range(max(1, min(3, steps))):
        t0 = time.perf_counter()
        nl.build(state.x, state.h, state.step)
        builds.append(time.perf_counter() - t0)
    nl.update(state.x, state.h, state.m, state.step)
    within = count_pairs_within(nl.X, nl.Y, nl.Z, nl.inv_h, nl.start, nl.end, nl.index)
    step, force = float(np.median(times)), float(np.median(forces))
    return {"N": n, "h": h, "step": _stats(times), "per_particle_step": step / n,
            "rebuilds_in_timed_steps": rebuilds, "force_evaluation": _stats(forces),
            "neighbours_per_particle": within / n, "list_entries_per_particle": nl.entries / n,
            "pair_terms_per_second": 2 * nl.entries / force, "list_build": _stats(builds)}


def _run_process(args, cwd, env):
    t0 = time.perf_counter()
    done = subprocess.run(args, cwd=cwd, env=env, capture_output=True, text=True, check=False)
    wall = time.perf_counter() - t0
    if done.returncode != 0:
        raise RuntimeError(f"{' '.join(args)} failed: {done.stderr.strip()[-500:]}")
    return wall, done


def whole_process(workdir, repeats, cold=True):
    """`toystar run params.toml` in a fresh folder: cold (empty numba cache), then warm
    (without `cold`, warm with the numba cache this process uses)."""
    from toystar.simulation.scene import dump_toml
    folder = Path(workdir) / "process"
    cache = Path(workdir) / "numba-cache"
    folder.mkdir()
    (folder / "params.toml").write_text(dump_toml(_table_1()))
    env = dict(os.environ, MPLBACKEND="Agg")
    if cold:
        env["NUMBA_CACHE_DIR"] = str(cache)
    cmd = [sys.executable, "-m", "toystar", "run", "-q", "--overwrite", "params.toml"]  # each run replaces the last
    cold = _run_process(cmd, folder, env)[0] if cold else None
    warm, outside = [], []
    for _ in range(repeats):
        warm.append(_run_process(cmd, folder, env)[0])
        summary = json.loads((folder / "output" / "summary.json").read_text())
        outside.append(warm[-1] - summary["compute_seconds"])
    # what a run imports before its set-up (numpy, numba, h5py, toystar); matplotlib is
    # imported by the first figure, inside final_outputs_seconds
    imports = [_run_process([sys.executable, "-c", "import toystar.cli, toystar.simulation.driver"], folder,
                            env)[0] for _ in range(repeats)]
    bare = [_run_process([sys.executable, "-c", "pass"], folder, env)[0] for _ in range(repeats)]
    return {"cold": cold, "warm": _stats(warm), "outside_loop_warm": _stats(outside),
            "compute_seconds_last_warm": summary["compute_seconds"],
            "set_up_seconds_last_warm": summary.get("set_up_seconds"),
            "final_outputs_last_warm": summary.get("final_outputs_seconds"),
            "import": _stats(imports), "interpreter": _stats(bare)}


def _rss_child(n, steps):
    """Run in a child: N particles, a few steps; print the peak RSS in bytes."""
    scaling(n, steps)
    print(json.dumps({"peak_rss": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024}))


def peak_memory(n, steps):
    env = dict(os.environ)
    done = subprocess.run([sys.executable, str(Path(__file__).resolve()), "--rss-child", str(n), str(steps)],
                          capture_output=True, text=True, env=env, check=False)
    if done.returncode != 0:
        raise RuntimeError(f"memory child failed: {done.stderr.strip()[-500:]}")
    rss = json.loads(done.stdout.strip().splitlines()[-1])["peak_rss"]
    return {"N": n, "peak_rss_bytes": rss, "bytes_per_particle": rss / n}


def long_run(workdir, n=100_000):
    """A full run to t = 20 at N = 1e5 (h scaled), snapshots every 1.0 included."""
    from toystar.simulation.driver import run_scene
    t0 = time.perf_counter()
    summary = run_scene(bench_scene(n=n, h=scaled_h(n), outdir=Path(workdir) / "long"), overwrite=True).summary
    return {"N": n, "wall": time.perf_counter() - t0, "compute_seconds": summary["compute_seconds"],
            "steps": summary["steps"], "neighbour_list_builds": summary["neighbour_list_builds"],
            "density_rms_error": summary["density_rms_error"], "time_split": summary["time_split"]}


def scene_cost(workdir, n=100_000, steps=20, repeats=3):
    """Cost follows the scene (issue 4): time per step of the full toy star (pressure,
    gravity, damping) against gravity + damping alone at the same N, best of repeats."""
    from toystar.simulation.driver import run_scene
    h = scaled_h(n)
    scenes = {"full": {"pressure": {"h": h}, "linear_gravity": {}, "damping": {"nu": 0.1}},
              "gravity_damping": {"linear_gravity": {}, "damping": {"nu": 0.1}}}
    per_step = {}
    for label, effects in scenes.items():
        raw = {"title": f"scene-cost-{label}",
               "initial": {"bodies": [{"N": n, "R": 0.75, "M": 2.0, "seed": 42}]},
               "time": {"t_end": steps * 0.01, "dt": 0.01},
               # a diagnostics row every 5 steps, as in the production run (a short run's
               # own cadence would record one every step)
               "output": {"snapshot_interval": 0.0, "plot": False, "diagnostics_every": 5},
               "effects": effects}
        times = []
        for k in range(repeats):
            result = run_scene(raw, outdir=Path(workdir) / f"scene-cost-{label}-{k}", overwrite=True)
            times.append(result.summary["compute_seconds"] / result.summary["steps"])
        per_step[label] = _stats(times)
    return {"N": n, "steps": steps, "per_step": per_step,
            "ratio": per_step["full"]["best"] / per_step["gravity_damping"]["best"]}


def gravity_cost(sizes, steps=5, direct_max=20_000):
    """What self-gravity costs (issue 14), at each N of a mk_ini ball with h scaled:
    one force evaluation of linear gravity, of the Barnes-Hut tree (theta = 0.5) and of
    the O(N^2) direct sum (measured up to direct_max, beyond that scaled as N^2), the
    tree's rms force error against the direct sum, and the time per step of the whole
    toy star (pressure + linear gravity + damping) against the self-gravitating one
    (pressure + self-gravity + damping)."""
    import numpy as np

    from toystar.parallel import PARALLEL_SUMS_MIN_PARTICLES
    from toystar.physics.external import add_linear_force
    from toystar.physics.gravity import acceleration_direct
    from toystar.physics.gravity_tree import tree_gravity
    from toystar.physics.polytrope import sample_ball
    from toystar.simulation.driver import run_scene

    def best(repeats, f, *args):
        f(*args)
        times = []
        for _ in range(repeats):
            t0 = time.perf_counter()
            f(*args)
            times.append(time.perf_counter() - t0)
        return min(times)

    out = []
    for n in sizes:
        x, _, m = sample_ball(n, 0.75, 2.0, 42)
        h = np.full(n, scaled_h(n))
        a = np.zeros((n, 3))
        parallel = n >= PARALLEL_SUMS_MIN_PARTICLES
        row = {"N": n, "linear_s": best(20, add_linear_force, a, x, 2.0),
               "tree_s": best(3, tree_gravity, x, m, h, 1.0, 0.5, parallel)}
        if n <= direct_max:
            exact = np.zeros((n, 3))
            row["direct_s"] = best(1, acceleration_direct, x, m, h, 1.0, exact)
            exact.fill(0.0)
            acceleration_direct(x, m, h, 1.0, exact)
            row["direct_measured"] = True
            tree = tree_gravity(x, m, h, 1.0, 0.5, parallel)[0]
            row["tree_rms_error"] = float(np.sqrt(np.mean(np.sum((tree - exact) ** 2, axis=1))
                                                / np.mean(np.sum(exact ** 2, axis=1))))
        else:
            last = max((r for r in out if r["direct_measured"]), key=lambda r: r["N"])
            row["direct_s"] = last["direct_s"] * (n / last["N"]) ** 2
            row["direct_measured"] = False
        for label, gravity in (("linear", {"linear_gravity": {}}), ("self", {"self_gravity": {"G": "auto"}})):
            raw = {"title": f"gravity-cost-{label}", "initial": {"bodies": [{"N": n, "R": 0.75, "M": 2.0, "seed": 42}]},
                   "time": {"t_end": steps * 0.01, "dt": 0.01},
                   "output": {"snapshot_interval": 0.0, "plot": False, "diagnostics_every": 5},
                   "effects": {"pressure": {"h": scaled_h(n)}, **gravity, "damping": {"nu": 0.1}}}
            with tempfile.TemporaryDirectory(prefix="toystar-bench-") as work:
                result = run_scene(raw, outdir=Path(work) / "out", overwrite=True)
            row[f"step_{label}_s"] = result.summary["compute_seconds"] / result.summary["steps"]
        out.append(row)
    return out


def speed_check(repeats=300):
    """The machine's speed just now: one serial density pass over a fixed list (the
    mk_ini ball, N = 1000, h = 0.2), best of `repeats`, in microseconds. A VM's speed
    drifts; this figure, taken before and after the bench, says how fast the machine was
    while it ran."""
    import numpy as np

    from toystar.compile.pair_passes import empty_particles, pair_pass
    from toystar.neighbours.verlet import VerletList
    from toystar.physics.polytrope import sample_ball
    from toystar.physics.sph import DENSITY
    x, _, m = sample_ball(1000, 0.75, 2.0, seed=42)
    nl = VerletList(0.0)
    nl.update(x, np.full(1000, 0.2), m)
    P = empty_particles((DENSITY,), 1000, {"kernel": 0, "K": 0.1, "gamma": 2.0})
    P = P._replace(x=nl.X, y=nl.Y, z=nl.Z, m=nl.m, inv_h=nl.inv_h)
    rows = pair_pass((DENSITY,), P).rows
    args = (0, 1000, *P, nl.start, nl.end, nl.index)
    rows(*args)
    best = np.inf
    for _ in range(repeats):
        t0 = time.perf_counter()
        rows(*args)
        best = min(best, time.perf_counter() - t0)
    return best * 1e6


def machine():
    import numba
    import numpy as np
    cpu = platform.processor() or "unknown"
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    return {"cpu": cpu, "cores": os.cpu_count(), "numba_threads": numba.get_num_threads(),
            "threading_layer": threading_layer(), "python": platform.python_version(),
            "numba": numba.__version__, "numpy": np.__version__, "platform": platform.platform()}


def threading_layer():
    import numba
    try:
        return numba.threading_layer()
    except ValueError:  # no parallel function has run yet
        return "not initialised"


if __name__ == "__main__":
    if len(sys.argv) != 4 or sys.argv[1] != "--rss-child":
        sys.exit("usage: python benchmarks/bench_measurements.py --rss-child N STEPS (peak_memory's child)")
    _rss_child(int(sys.argv[2]), int(sys.argv[3]))
