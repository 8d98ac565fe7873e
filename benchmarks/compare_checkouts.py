"""Side-by-side speed of two toystar checkouts, e.g. the code before and after a change.

    git worktree add /tmp/before 2961c52
    python benchmarks/compare_checkouts.py /tmp/before .                 # separate processes
    python benchmarks/compare_checkouts.py --in-process /tmp/before      # one process
    python benchmarks/compare_checkouts.py --build /tmp/before           # list builds, one process

--in-process imports the first checkout's package under another name (a copy with its
imports rewritten, in a temporary folder) beside the installed toystar, and runs the
production run with each alternately in one process: the fairest comparison on a
machine whose speed drifts. It prints the medians, the bests and the best run's time
split of each. --build does the same for one neighbour-list build (in_process_build).

Each measurement runs in a fresh process with PYTHONPATH set to one checkout, the two
checkouts alternating, after one warm-up run each (so both read their numba caches):

* the production run's time loop (Table 1, N = 1000, 2000 steps, 21 snapshots), and
* one step at N = 10^5 (h = 0.2 (1000/N)^(1/3), the mk_ini ball, dt = 0.01: the
  time loop of 10 steps, divided by 10),

and prints the medians and their ratio (second / first). Works with the layout before
the core redesign (toystar.driver) and after it (toystar.simulation.driver).
"""

import json
import os
import statistics
import subprocess
import sys
import tempfile

CHILD = r'''
import json, sys, tempfile
try:
    from toystar.simulation.driver import run_scene
except ImportError:
    from toystar.driver import run_scene
n, t_end, snap = int(sys.argv[1]), float(sys.argv[2]), float(sys.argv[3])
scene = {"title": "toystar", "star": {"n": 1.0, "K": 0.1, "R": 0.75, "M": 2.0},
         "initial": {"N": n, "seed": 42},
         "time": {"t_end": t_end, "dt": 0.01, "integrator": "leapfrog"},
         "output": {"dir": tempfile.mkdtemp(), "snapshot_interval": snap, "plot": False},
         "effects": {"pressure": {"h": 0.2 * (1000.0 / n) ** (1.0 / 3.0), "kernel": "cubic_spline"},
                     "linear_gravity": {"lambda": "auto"}, "damping": {"nu": 0.1}}}
s = run_scene(scene).summary
print(json.dumps({"seconds": s["compute_seconds"], "steps": s["steps"], "rms": s.get("density_rms_error")}))
'''

CASES = {"production run, time loop (s)": (1000, 20.0, 1.0, 1), "one step at N = 1e5 (s)": (100_000, 0.1, 0.0, 10)}


def measure(checkout, n, t_end, snap):
    env = dict(os.environ, PYTHONPATH=os.path.abspath(checkout))
    out = subprocess.run([sys.executable, "-c", CHILD, str(n), str(t_end), str(snap)], env=env,
                         capture_output=True, text=True, check=True, cwd=tempfile.gettempdir())
    return json.loads(out.stdout.strip().splitlines()[-1])


def _scene(n, t_end, snapshot_interval):
    """The Table-1 scene at N particles (h = 0.2 (1000/N)^(1/3)), for the in-process runs
    (CHILD spells out the same scene: it runs in checkouts that lack this file)."""
    return {"title": "toystar", "star": {"n": 1.0, "K": 0.1, "R": 0.75, "M": 2.0},
            "initial": {"N": n, "seed": 42}, "time": {"t_end": t_end, "dt": 0.01, "integrator": "leapfrog"},
            "output": {"dir": tempfile.mkdtemp(), "snapshot_interval": snapshot_interval, "plot": False},
            "effects": {"pressure": {"h": _h(n), "kernel": "cubic_spline"}, "linear_gravity": {"lambda": "auto"},
                        "damping": {"nu": 0.1}}}


def _h(n):
    return 0.2 * (1000.0 / n) ** (1.0 / 3.0)


def _import_before(before):
    """Import the checkout `before` as the package toystar_before (a copy with its
    imports rewritten, in a temporary folder), beside the installed toystar."""
    import re
    import shutil
    folder = tempfile.mkdtemp()
    shutil.copytree(os.path.join(before, "toystar"), os.path.join(folder, "toystar_before"),
                    ignore=shutil.ignore_patterns("__pycache__"))
    for root, _, files in os.walk(os.path.join(folder, "toystar_before")):
        for name in files:
            if name.endswith(".py"):
                path = os.path.join(root, name)
                with open(path) as f:
                    text = f.read()
                text = re.sub(r"\btoystar\.", "toystar_before.", text).replace("from toystar import",
                                                                             "from toystar_before import")
                with open(path, "w") as f:
                    f.write(text)
    sys.path.insert(0, folder)


def in_process(before, repeats=5, snapshot_interval=1.0):
    _import_before(before)
    import importlib
    runners = {}
    for label, package in (("before", "toystar_before"), ("now", "toystar")):
        for module in (f"{package}.simulation.driver", f"{package}.driver"):
            try:
                runners[label] = importlib.import_module(module).run_scene
                break
            except ImportError:
                continue
    if len(runners) != 2:
        raise SystemExit(f"could not import the driver of both checkouts (found {sorted(runners)})")

    def scene():
        return _scene(1000, 20.0, snapshot_interval)
    for run in runners.values():  # warm-up
        run(scene())
    runs = {label: [] for label in runners}
    for _ in range(repeats):
        for label, run in runners.items():
            runs[label].append(run(scene()).summary)
    for label, summaries in runs.items():
        times = [s["compute_seconds"] for s in summaries]
        best = min(summaries, key=lambda s: s["compute_seconds"])
        split = ", ".join(f"{k} {v:.3f}" for k, v in best["time_split"].items())
        print(f"production run (snapshot_interval {snapshot_interval:g}), {label}: median "
              f"{statistics.median(times):.3f} s, best {min(times):.3f} s ({split})")


def in_process_build(before, repeats=7):
    """One neighbour-list build (build_verlet_list, the chunks' room from the build
    before, as a run rebuilds) of each checkout, alternating in one process: at the
    production run's final state (N = 1000, radius h + skin = 0.25) and at N = 10^5
    after 30 steps from the mk_ini ball (radius h, the list the run rebuilds every
    step). Prints the medians of each round's best of many calls, and the median of
    the rounds' ratios."""
    import time

    _import_before(before)
    import toystar_before.neighbours.verlet as earlier

    import toystar.neighbours.verlet as now
    from toystar.simulation.driver import run_scene

    for n, t_end, radius, calls in ((1000, 20.0, 0.25, 200), (100_000, 0.3, _h(100_000), 5)):
        x = run_scene(_scene(n, t_end, 0.0)).state.x
        lists = {m: m.build_verlet_list(x, radius) for m in (earlier, now)}
        rounds = {earlier: [], now: []}
        for _ in range(repeats):
            for m, built in lists.items():
                times = []
                for _ in range(calls):
                    t0 = time.perf_counter()
                    m.build_verlet_list(x, radius, built[4], built[3])
                    times.append(time.perf_counter() - t0)
                rounds[m].append(min(times))
        ratio = statistics.median(b / a for a, b in zip(rounds[earlier], rounds[now]))
        print(f"list build, N = {n}: before {1e3 * statistics.median(rounds[earlier]):.3f} ms, now "
              f"{1e3 * statistics.median(rounds[now]):.3f} ms; ratio {ratio:.3f} (entries "
              f"{int(lists[earlier][4].sum())} and {int(lists[now][4].sum())})")


def main(argv=None):
    argv = sys.argv[1:] if argv is None else argv
    if argv and argv[0] == "--build":
        in_process_build(argv[1], int(argv[2]) if len(argv) > 2 else 7)
        return 0
    if argv and argv[0] == "--in-process":
        for interval in (1.0, 0.0):
            in_process(argv[1], int(argv[2]) if len(argv) > 2 else 5, interval)
        return 0
    if len(argv) < 2:
        print(__doc__)
        return 2
    first, second = argv[0], argv[1]
    repeats = int(argv[2]) if len(argv) > 2 else 5
    for label, (n, t_end, snap, per) in CASES.items():
        for checkout in (first, second):  # warm-up: compile or load the caches
            measure(checkout, n, t_end, snap)
        times = {first: [], second: []}
        for _ in range(repeats):
            for checkout in (first, second):
                times[checkout].append(measure(checkout, n, t_end, snap)["seconds"] / per)
        a, b = statistics.median(times[first]), statistics.median(times[second])
        print(f"{label}: {first} {a:.4g} (best {min(times[first]):.4g}), {second} {b:.4g} "
              f"(best {min(times[second]):.4g}); ratio {b / a:.3f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
