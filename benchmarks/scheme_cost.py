"""The cost per step of each SPH scheme (docs/developer/schemes.md) as a ratio to the
standard grad-h scheme: the `quadrupole` scene's star (Wendland C4, adaptive h,
eta = 2.6) at N, stepped in the same process, interleaved; the best wall time per
leapfrog step of each over the repeats, the spread (best to worst) and the ratio.

    NUMBA_NUM_THREADS=1 python benchmarks/scheme_cost.py [N] [steps] [repeats]
"""

import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path[:0] = [str(ROOT), str(ROOT / "benchmarks")]

from stepping import timed_steps  # noqa: E402

from toystar.schemes import REGISTRY  # noqa: E402
from toystar.simulation.scene import load_scene  # noqa: E402


def stepper(scheme, N):
    raw = load_scene("quadrupole").raw
    raw = dict(raw, initial=dict(raw["initial"], N=N), output=dict(raw["output"], snapshot_interval=0.0, plot=False),
               effects=dict(raw["effects"], pressure=dict(raw["effects"]["pressure"], scheme=scheme)))
    return timed_steps(raw, warm=5)


def main(N=4000, steps=20, repeats=5):
    steppers = {s: stepper(s, N) for s in REGISTRY}
    times = {s: [] for s in REGISTRY}
    for _ in range(repeats):
        for s in REGISTRY:
            times[s].append(steppers[s](steps))
    best = {s: min(t) for s, t in times.items()}
    print(f"quadrupole star, N = {N}, best of {repeats} x {steps} steps, ms a step (spread best-worst):")
    for s in REGISTRY:
        print(f"  {s:8s} {1e3 * best[s]:8.2f} ({1e3 * (max(times[s]) - best[s]):.2f})  "
              f"x{best[s] / best['gradh']:.3f} of gradh")


if __name__ == "__main__":
    main(*(int(a) for a in sys.argv[1:4]))
