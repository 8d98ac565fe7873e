"""The constant-alpha viscosity's cost in two checkouts side by side (docs/viscosity.md,
"Cost"): Table 1's run without and with [effects.viscosity] alpha = 1, beta = 2 (no
switch key, so that a checkout from before the switches runs it too), stepped in one
process per checkout, best of 10 x 200 steps, one thread; the checkouts alternating in
fresh processes, the medians of the rounds.

    git worktree add /tmp/before 6ffc83e
    python benchmarks/viscosity_side_by_side.py /tmp/before . [--rounds 3]
"""

import argparse
import statistics

from checkout_runs import alternate, json_child

CHILD = r'''
import json, sys, tempfile, time, tomllib
sys.path[:0] = ["tests"]
from scenes import scene
from toystar.simulation.initial import make_initial_state
from toystar.simulation.run import Run
from toystar.simulation.scene import dump_toml, parse_scene


def stepper(viscous):
    raw = scene()
    if viscous:
        raw["effects"]["viscosity"] = {"alpha": 1.0, "beta": 2.0}
    parsed = parse_scene(tomllib.loads(dump_toml(raw)), "<cost>")
    state = make_initial_state(parsed)
    run = Run(parsed, "", tempfile.gettempdir())
    run.system.prepare(state)
    run.system.accelerate(state)
    run.system.after_step(state, 0.0)
    dt = parsed.time["dt"]

    def steps(n):
        t0 = time.perf_counter()
        for _ in range(n):
            run.integrator(state, run.system, dt)
            state.step += 1
            run.system.after_step(state, dt)
        return (time.perf_counter() - t0) / n
    steps(20)
    return steps


steppers = {"without": stepper(False), "with": stepper(True)}
times = {k: [] for k in steppers}
for _ in range(10):
    for k, steps in steppers.items():
        times[k].append(steps(200))
print("JSON" + json.dumps({k: min(t) for k, t in times.items()}))
'''


def main(argv=None):
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("base", help="the checkout before")
    p.add_argument("now", help="the checkout now")
    p.add_argument("--rounds", type=int, default=3)
    a = p.parse_args(argv)
    rounds = alternate({"base": a.base, "now": a.now},
                       lambda checkout: json_child(CHILD, checkout, {"NUMBA_NUM_THREADS": "1"},
                                                   who="viscosity_side_by_side.py"), a.rounds)
    print(f"Table 1 (N = 1000, one thread), ms a step, best of 10 x 200, medians of {a.rounds} rounds:")
    figures = {}
    for label, runs in rounds.items():
        w, v = (statistics.median(r[k] for r in runs) for k in ("without", "with"))
        figures[label] = {"without": w, "with": v}
        print(f"  {label:4s} without viscosity {1e3 * w:.3f}, with alpha = 1, beta = 2 {1e3 * v:.3f}: {v / w:.2f}x")
    return figures


if __name__ == "__main__":
    main()
