"""The bench: how fast toystar is on this machine (``toystar bench`` from a checkout, or
``python benchmarks/bench.py --quick`` from the repository root).

Measures (each figure is explained in docs/performance.md):

* the production run (Table 1: N = 1000, h = 0.2, dt = 0.01, 2000 leapfrog steps)
  warm: the time loop as the run reports it (snapshots included), median and best of
  several repeats, and the same run by the honest baseline in the same process
  (``benchmarks/baseline.py``: a parallel O(N^2) numba loop, what a student who
  knows numba writes), and their ratio;
* time per particle-step, neighbours per particle and pair interactions per second
  for N = 10^3 ... 10^6 with h = 0.2 (1000/N)^(1/3), a few steps each from a
  mk_ini-style ball, and the time of one neighbour-list build;
* the production run to t = 4 beside one busy process per core (a loaded machine),
  the default thread count against one thread, alternating;
* the whole-process wall time of ``toystar run params.toml``, cold (empty numba
  cache) and warm, the time the process spends importing, and the part of the warm
  process outside the time loop;
* peak RSS per particle at N = 10^6, in a child process;
* optionally the peer rows: PySPH (``--peer-python``) and Phantom (``--phantom-src``),
  each on the same problem from the same particle file, alternating;
* optionally (``--long``) a full N = 10^5 run to t = 20.

Timings on a shared machine are noisy: every figure is the median (and best) of
repeats, and the table says how many. The JSON holds every raw timing.

The measurements are in ``bench_measurements.py``, the table and the figure in
``bench_report.py``; the options are ``toystar bench``'s (``toystar.cli``).
"""

import argparse
import json
import sys
import tempfile
import time
from pathlib import Path

from bench_measurements import (
    adaptive_cost,
    gravity_cost,
    loaded_machine,
    long_run,
    machine,
    peak_memory,
    production,
    scaling,
    scene_cost,
    speed_check,
    threading_layer,
    whole_process,
)
from bench_report import report, scaling_plot
from phantom_peer import main as phantom_peer
from pysph_peer import has_pysph
from pysph_peer import main as pysph_peer

SIZES = (1000, 10_000, 100_000, 1_000_000)


def run_bench(args):
    results = {"machine": machine(), "quick": args.quick,
               "when": time.strftime("%Y-%m-%d %H:%M:%S"), "speed_check_us": [speed_check()]}
    sizes = [int(float(s)) for s in args.sizes.split(",")] if args.sizes else (
        [1000, 10_000] if args.quick else list(SIZES))
    with tempfile.TemporaryDirectory(prefix="toystar-bench-") as work:
        say = (lambda *a: None) if args.json_only else (lambda msg: print(msg, file=sys.stderr, flush=True))
        say("production run ...")
        if args.quick:  # 200 steps, and 20 of the baseline
            results["production"] = production(work, 1, 20, t_end=2.0)
        else:
            results["production"] = production(work, args.repeats, 2000)
        results["machine"]["threading_layer"] = threading_layer()
        results["scaling"] = []
        for n in sizes:
            say(f"N = {n} ...")
            results["scaling"].append(scaling(n, 2 if args.quick else args.steps))
        n_cost = 10_000 if args.quick else 100_000
        say(f"cost of a scene without pressure, N = {n_cost} ...")
        results["scene_cost"] = scene_cost(work, n_cost, 5 if args.quick else 20, 1 if args.quick else 3)
        say("adaptive smoothing lengths against fixed h ...")
        results["adaptive_cost"] = adaptive_cost(work, 1 if args.quick else 7, t_end=2.0 if args.quick else 20.0)
        say("self-gravity against linear gravity ...")
        results["gravity_cost"] = gravity_cost([1000, 10_000] if args.quick else [1000, 10_000, 100_000],
                                               2 if args.quick else 5)
        say("the production run beside one busy process per core ...")
        results["loaded_machine"] = (loaded_machine(work, 1, t_end=1.0) if args.quick
                                     else loaded_machine(work, args.repeats, t_end=4.0))
        peer_python = args.peer_python or sys.executable
        if args.quick:
            results["peer"] = None  # PySPH's first run compiles for a minute
        elif has_pysph(peer_python):
            say("PySPH on the same problem (benchmarks/pysph_peer.py) ...")
            results["peer"] = pysph_peer(["--pysph-python", peer_python, "--rounds", str(args.repeats)])
        else:
            say(f"PySPH is not installed for {peer_python}: no peer row (--peer-python names one that has it)")
            results["peer"] = None
        if args.quick:
            results["phantom"] = None  # its first run builds Phantom for minutes
        elif args.phantom_src:
            say("Phantom on the same problem (benchmarks/phantom_peer.py) ...")
            results["phantom"] = phantom_peer(["--phantom-src", args.phantom_src, "--rounds", str(args.repeats)])
        else:
            say("no Phantom source tree given: no Phantom row (--phantom-src DIR names one)")
            results["phantom"] = None
        if not args.no_process:
            say("whole process, cold and warm ...")
            results["process"] = whole_process(work, 1 if args.quick else 3, cold=not args.quick)
        if not args.no_memory:
            n_mem = 20_000 if args.quick else 1_000_000
            say(f"peak memory at N = {n_mem} ...")
            results["memory"] = peak_memory(n_mem, 2)
        if args.long:
            say("full N = 1e5 run to t = 20 ...")
            results["long_run"] = long_run(work)
    results["speed_check_us"].append(speed_check())
    Path(args.out).write_text(json.dumps(results, indent=2) + "\n")
    if args.plot:
        scaling_plot(results, args.plot)
    if not args.json_only:
        print(report(results))
        print(f"raw figures in {args.out}" + (f", plot in {args.plot}" if args.plot else ""))
    return 0


def main(argv=None):
    """``python benchmarks/bench.py [options]``: ``toystar bench`` without the CLI."""
    from toystar.tools.bench_verb import add_bench_arguments
    parser = argparse.ArgumentParser(prog="python benchmarks/bench.py",
                                     description="measure toystar's speed (the options of toystar bench)")
    add_bench_arguments(parser)
    return run_bench(parser.parse_args(argv))


if __name__ == "__main__":
    sys.exit(main())
