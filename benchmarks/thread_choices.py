"""The threading choices side by side: the production run's time loop (Table 1, N = 1000,
from the mk_ini ball) in a fresh process per measurement, one process per choice in
each round, the choices alternating, on a quiet machine and beside a competing load of
one busy process per core (started here, killed when the measurement ends, also on an
error or Ctrl-C).

    python benchmarks/thread_choices.py [--checkout DIR] [--base DIR] [--t-end 4] [--rounds 5]
                                        [--n 1000] [--load quiet,loaded] [--choices default,serial,...]

A choice is a set of environment variables for the child (CHOICES below); with --base,
a choice written base:NAME runs in that other checkout (e.g. the code before a change),
in the same rounds. Each figure
is the median over the rounds of the choice's time loop divided by the serial one of
the same round (so a machine whose speed drifts over minutes disturbs it least), with
the spread of those ratios; the medians of the times themselves are printed beside.
The thread count never changes a result (tests/test_speed_paths.py), so every choice
ends with the same interior density error, which the child reports and this checks.
"""

import argparse
import json
import os
import statistics
import subprocess
import sys
import tempfile

from busy import busy_cores

CHILD = r'''
import json, sys, tempfile
from toystar.simulation.driver import run_scene
n, t_end = int(sys.argv[1]), float(sys.argv[2])
scene = {"title": "toystar", "star": {"n": 1.0, "K": 0.1, "R": 0.75, "M": 2.0},
         "initial": {"N": n, "seed": 42},
         "time": {"t_end": t_end, "dt": 0.01, "integrator": "leapfrog"},
         "output": {"dir": tempfile.mkdtemp(), "snapshot_interval": 1.0, "plot": False},
         "effects": {"pressure": {"h": 0.2 * (1000.0 / n) ** (1.0 / 3.0), "kernel": "cubic_spline"},
                     "linear_gravity": {"lambda": "auto"}, "damping": {"nu": 0.1}}}
s = run_scene(scene).summary
print(json.dumps({"seconds": s["compute_seconds"], "rms": s.get("density_rms_error")}))
'''

# the environment of each choice (added to this process's, with the variables toystar
# or numba read about threads removed first, so that only the choice's own apply)
CHOICES = {
    "default": {},
    "serial": {"NUMBA_NUM_THREADS": "1"},
    "passive": {"OMP_WAIT_POLICY": "passive"},
    "active": {"OMP_WAIT_POLICY": "active"},
    "spin=0": {"GOMP_SPINCOUNT": "0"},
    "spin=2000": {"GOMP_SPINCOUNT": "2000"},
    "spin=20000": {"GOMP_SPINCOUNT": "20000"},
    "spin=200000": {"GOMP_SPINCOUNT": "200000"},
    "workqueue": {"NUMBA_THREADING_LAYER": "workqueue"},
    "tbb": {"NUMBA_THREADING_LAYER": "tbb"},
}
THREAD_VARIABLES = ("OMP_WAIT_POLICY", "GOMP_SPINCOUNT", "NUMBA_NUM_THREADS", "NUMBA_THREADING_LAYER",
                    "TOYSTAR_THREADS")


def measure(checkouts, choice, n, t_end):
    where, _, name = choice.rpartition(":")
    env = {k: v for k, v in os.environ.items() if k not in THREAD_VARIABLES}
    env.update(CHOICES[name], PYTHONPATH=os.path.abspath(checkouts[where or "now"]))
    out = subprocess.run([sys.executable, "-c", CHILD, str(n), str(t_end)], env=env, capture_output=True,
                         text=True, check=True, cwd=tempfile.gettempdir())
    return json.loads(out.stdout.strip().splitlines()[-1])


def series(checkouts, choices, n, t_end, rounds):
    """{choice: [seconds of each round]} and the density errors, choices alternating."""
    times = {c: [] for c in choices}
    errors = set()
    for c in choices:  # the caches, and numba's first load, before the first timed round
        measure(checkouts, c, n, t_end)
    for _ in range(rounds):
        for c in choices:
            r = measure(checkouts, c, n, t_end)
            times[c].append(r["seconds"])
            errors.add(r["rms"])
    return times, errors


def table(times, reference="serial"):
    rows = []
    for c, ts in times.items():
        line = f"  {c:12s} median {statistics.median(ts):.3f} s (best {min(ts):.3f})"
        if reference in times:
            ratios = [t / s for t, s in zip(ts, times[reference])]
            line += (f"; / {reference}: median {statistics.median(ratios):.2f} "
                     f"(rounds {min(ratios):.2f}-{max(ratios):.2f})")
        rows.append(line)
    return "\n".join(rows)


def main(argv=None):
    parser = argparse.ArgumentParser(prog="python benchmarks/thread_choices.py", description=__doc__.split("\n\n")[0])
    parser.add_argument("--checkout", default=".", help="the toystar checkout to run (default: .)")
    parser.add_argument("--base", help="a second checkout, for the choices written base:NAME")
    parser.add_argument("--n", type=int, default=1000)
    parser.add_argument("--t-end", type=float, default=4.0)
    parser.add_argument("--rounds", type=int, default=5)
    parser.add_argument("--load", default="quiet,loaded", help="quiet, loaded or both (comma-separated)")
    parser.add_argument("--choices", default="default,serial,passive,spin=2000,workqueue",
                        help=f"comma-separated, of {', '.join(CHOICES)}")
    args = parser.parse_args(argv)
    choices = args.choices.split(",")
    checkouts = {"now": args.checkout, "base": args.base}
    for c in choices:
        where, _, name = c.rpartition(":")
        if name not in CHOICES or where not in ("", "base") or (where and not args.base):
            parser.error(f"unknown choice {c!r} (base:NAME needs --base)")
    for load in args.load.split(","):
        if load == "loaded":
            with busy_cores():
                times, errors = series(checkouts, choices, args.n, args.t_end, args.rounds)
        else:
            times, errors = series(checkouts, choices, args.n, args.t_end, args.rounds)
        print(f"{load}, N = {args.n} to t = {args.t_end:g}, {args.rounds} rounds, load average "
              f"{os.getloadavg()[0]:.1f} (density errors {sorted(errors)}):")
        print(table(times), flush=True)
        if len(errors) > 1:
            print("  the choices ended with different results", file=sys.stderr)
            return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
