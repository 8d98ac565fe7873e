"""Side-by-side speed of two toystar checkouts, e.g. the code before and after a change.

    git worktree add /tmp/before 2961c52
    python benchmarks/compare_checkouts.py /tmp/before .

Each measurement runs in a fresh process with PYTHONPATH set to one checkout, the two
checkouts alternating, after one warm-up run each (so both read their numba caches):

* the production run's time loop (Table 1, N = 1000, 2000 steps, 21 snapshots), and
* one step at N = 10^5 (h = 0.2 (1000/N)^(1/3), the mk_ini ball, dt = 0.01: the
  time loop of 10 steps, divided by 10),

and prints the medians and their ratio (second / first). Works with the layout before
the core redesign (toystar.driver) and after it (toystar.run.driver).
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
    from toystar.run.driver import run_scene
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


def main(argv=None):
    argv = sys.argv[1:] if argv is None else argv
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
