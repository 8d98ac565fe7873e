"""Self-gravity's cost in two checkouts side by side (docs/self-gravity.md, "Cost"): in
each, bench_measurements.gravity_cost at N = 10^4 and 10^5 (one tree force evaluation,
best of 3; a whole step of the star with linear gravity and with self-gravity, mean of
5; the tree's rms force error at 10^4), the checkouts alternating in fresh processes;
the medians of the rounds. The thread count is the environment's (NUMBA_NUM_THREADS).

    git worktree add /tmp/before ee6a8ab
    python benchmarks/gravity_side_by_side.py /tmp/before . [--rounds 3]
"""

import argparse
import os
import statistics

from checkout_runs import alternate, json_child

SIZES = (10_000, 100_000)
CHILD = r'''
import json, sys
sys.path.insert(0, "benchmarks")
from bench_measurements import gravity_cost
print("JSON" + json.dumps(gravity_cost(SIZES, direct_max=10_000)))
'''.replace("SIZES", repr(list(SIZES)))


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("base", help="the checkout before")
    p.add_argument("now", help="the checkout now")
    p.add_argument("--rounds", type=int, default=3)
    a = p.parse_args(argv)
    rounds = alternate({"base": a.base, "now": a.now},
                       lambda checkout: json_child(CHILD, checkout, who="gravity_side_by_side.py"), a.rounds)
    threads = os.environ.get("NUMBA_NUM_THREADS", "all cores")
    print(f"self-gravity (theta = 0.5) against linear gravity, medians of {a.rounds} rounds, threads: {threads}")
    figures = {}
    for label, runs in rounds.items():
        for i, n in enumerate(SIZES):
            rows = [r[i] for r in runs]
            med = {k: statistics.median(r[k] for r in rows) for k in ("tree_s", "step_linear_s", "step_self_s")}
            med["tree_rms_error"] = rows[0].get("tree_rms_error")
            figures[f"{label}/N{n}"] = med
            error = f", force error {100 * med['tree_rms_error']:.3g} % rms" if med["tree_rms_error"] else ""
            print(f"  {label:4s} N = {n:6d}: tree {1e3 * med['tree_s']:.1f} ms, step with linear gravity "
                  f"{1e3 * med['step_linear_s']:.2f} ms, with self-gravity {1e3 * med['step_self_s']:.1f} ms: "
                  f"{med['step_self_s'] / med['step_linear_s']:.1f}x{error}")
    return figures


if __name__ == "__main__":
    main()
