"""Where the time loop's time goes, from a py-spy profile: the fraction of the samples
inside TimeLoop.evolve that fall in each part of a step (issue 33's breakdown).

    pip install py-spy
    NUMBA_NUM_THREADS=1 py-spy record -r 500 -f raw -o prof.txt -- toystar run --overwrite params.toml
    python benchmarks/loop_profile.py prof.txt

A sample is counted under the first part (in the order of PARTS) whose function is on
its stack; compiled loops show as the Python frame that called them. py-spy samples
wall-clock time, so on a loaded machine the parts that wait on the CPU weigh as much
as the parts that run: compare fractions, not seconds.
"""

import collections
import sys

PARTS = (  # (part, a function on the stack)
    ("pair passes (density, force)", "PairPass.__call__"),
    ("list builds", "VerletList.build"),
    ("list check (positions into cell order, the largest move)", "gather_sorted"),
    ("scatter out of cell order", "scatter_sorted"),
    ("kick-drift pass", "kick_drift"),
    ("kick pass with the watchdog's check", "kick"),
    ("linear gravity", "LinearGravity.accelerate"),
    ("diagnostics rows", "Run.record"),
    ("snapshots", "Run.snapshot"),
    ("diagnostics file", "Run.write_diagnostics"),
    ("energy watchdog", "Watchdog.check_energies"),
    ("time step choice", "choose_dt"),
    ("threads by load", "ThreadsByLoad.tick"),
)


def breakdown(path):
    counts, total = collections.Counter(), 0
    with open(path) as f:
        for line in f:
            stack, n = line.rsplit(" ", 1)
            frames = [frame.split(" (")[0] for frame in stack.split(";")]
            if "TimeLoop.evolve" not in frames:
                continue
            total += int(n)
            part = next((name for name, fn in PARTS if fn in frames), "other Python of the step")
            counts[part] += int(n)
    return counts, total


def main(argv):
    counts, total = breakdown(argv[1])
    print(f"{total} samples in the time loop")
    for part, n in counts.most_common():
        print(f"  {n / total:6.1%}  {part}")


if __name__ == "__main__":
    main(sys.argv)
