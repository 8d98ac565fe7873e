"""The cost of the artificial viscosity and of its switches (docs/viscosity.md): Table
1's run without [effects.viscosity], with it (no switch), with switch = "balsara" and
with switch = "cullen-dehnen", stepped in the same process, interleaved; the best wall
time per leapfrog step of each over the repeats, the spread of the repeats (best to
worst) and the ratios to the run without viscosity and to the viscosity without switch.

    NUMBA_NUM_THREADS=1 python benchmarks/viscosity_cost.py [steps] [repeats]
"""

import sys
import tempfile
import time
import tomllib
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path[:0] = [str(ROOT), str(ROOT / "tests")]

from scenes import scene  # noqa: E402

from toystar.simulation.initial import make_initial_state  # noqa: E402
from toystar.simulation.run import Run  # noqa: E402
from toystar.simulation.scene import dump_toml, parse_scene  # noqa: E402

VARIANTS = ("without", "none", "balsara", "cullen-dehnen")  # without viscosity, then its switch values


def stepper(variant):
    raw = scene()
    if variant != "without":
        raw["effects"]["viscosity"] = {"alpha": 1.0, "beta": 2.0, "switch": variant}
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
    steps(20)  # compiled and warm
    return steps


def main(steps=200, repeats=7):
    steppers = {v: stepper(v) for v in VARIANTS}
    times = {v: [] for v in VARIANTS}
    for _ in range(repeats):
        for v in VARIANTS:
            times[v].append(steppers[v](steps))
    best = {v: min(t) for v, t in times.items()}
    print(f"Table 1 (N = 1000), best of {repeats} x {steps} steps, ms a step (spread best-worst):")
    for v in VARIANTS:
        label = "without viscosity" if v == "without" else f"viscosity, switch = {v!r}"
        print(f"  {label:34s} {1e3 * best[v]:7.3f} ({1e3 * (max(times[v]) - best[v]):.3f})  "
              f"x{best[v] / best['without']:.3f} of without, x{best[v] / best['none']:.3f} of no switch")


if __name__ == "__main__":
    main(*(int(a) for a in sys.argv[1:3]))
