"""Two checkouts side by side, in alternating processes: the production run's time loop
(Table 1, N = 1000 to t = 20), the same run with adaptive h, and one step at N = 1e5
(the mean of 10). Each case is run once in each checkout first (numba's caches), then
ROUNDS times alternating; the figure is the median of the round-by-round ratios
(now / base), which a machine whose speed drifts over minutes disturbs least.

    python benchmarks/side_by_side.py BASE_CHECKOUT NOW_CHECKOUT [ROUNDS]

Only the public ``run_scene`` with a scene dict is used, so any checkout of toystar
since the scene dicts compares. Each process runs in a fresh temporary folder."""
import json
import os
import statistics
import subprocess
import sys
import tempfile

CHILD = r'''
import json, sys, tempfile
from toystar.simulation.driver import run_scene
n, t_end, snap, adaptive = int(sys.argv[1]), float(sys.argv[2]), float(sys.argv[3]), sys.argv[4] == "1"
h = "adaptive" if adaptive else 0.2 * (1000.0 / n) ** (1.0 / 3.0)
scene = {"title": "toystar", "star": {"n": 1.0, "K": 0.1, "R": 0.75, "M": 2.0},
         "initial": {"N": n, "seed": 42},
         "time": {"t_end": t_end, "dt": 0.01, "integrator": "leapfrog"},
         "output": {"dir": tempfile.mkdtemp(), "snapshot_interval": snap, "plot": False},
         "effects": {"pressure": {"h": h, "kernel": "cubic_spline"},
                     "linear_gravity": {"lambda": "auto"}, "damping": {"nu": 0.1}}}
s = run_scene(scene).summary
print(json.dumps({"seconds": s["compute_seconds"], "rms": s.get("density_rms_error")}))
'''
CASES = {"production time loop (s)": (1000, 20.0, 1.0, 0, 1), "adaptive run (s)": (1000, 20.0, 1.0, 1, 1),
         "one step at N = 1e5 (s)": (100_000, 0.1, 0.0, 0, 10)}

def measure(checkout, case):
    n, t_end, snap, adaptive, per = case
    env = dict(os.environ, PYTHONPATH=os.path.abspath(checkout))
    out = subprocess.run([sys.executable, "-c", CHILD, str(n), str(t_end), str(snap), str(adaptive)], env=env,
                         capture_output=True, text=True, check=True, cwd=tempfile.mkdtemp())
    r = json.loads(out.stdout.strip().splitlines()[-1])
    return r["seconds"] / per, r["rms"]

base, now = sys.argv[1], sys.argv[2]
rounds = int(sys.argv[3]) if len(sys.argv) > 3 else 5
for label, case in CASES.items():
    for c in (base, now):
        measure(c, case)  # warm-up: the caches
    tb, tn, ratios = [], [], []
    for _ in range(rounds):
        a, ra = measure(base, case)
        b, rb = measure(now, case)
        tb.append(a)
        tn.append(b)
        ratios.append(b / a)
    print(f"{label}: base median {statistics.median(tb):.4g}, now median {statistics.median(tn):.4g}; "
          f"median of round ratios {statistics.median(ratios):.3f} (ratios {', '.join(f'{r:.3f}' for r in ratios)}); "
          f"rms base {ra} now {rb}", flush=True)
