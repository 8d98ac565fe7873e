"""The cost of the artificial viscosity and of its switches (docs/viscosity.md): Table
1's run without [effects.viscosity], with it (no switch), with switch = "balsara" and
with switch = "cullen-dehnen", stepped in the same process, interleaved; the best wall
time per leapfrog step of each over the repeats, the spread of the repeats (best to
worst) and the ratios to the run without viscosity and to the viscosity without switch.

    NUMBA_NUM_THREADS=1 python benchmarks/viscosity_cost.py [steps] [repeats]
"""

import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path[:0] = [str(ROOT), str(ROOT / "tests"), str(ROOT / "benchmarks")]

from scenes import scene  # noqa: E402
from stepping import timed_steps  # noqa: E402

VARIANTS = ("without", "none", "balsara", "cullen-dehnen")  # without viscosity, then its switch values


def stepper(variant):
    raw = scene()
    if variant != "without":
        raw["effects"]["viscosity"] = {"alpha": 1.0, "beta": 2.0, "switch": variant}
    return timed_steps(raw, warm=20)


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
