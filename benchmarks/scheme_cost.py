"""The cost per step of each SPH scheme (docs/developer/schemes.md) as a ratio to the
standard grad-h scheme: the `quadrupole` scene's star (Wendland C4, adaptive h,
eta = 2.6) at N, stepped in the same process, interleaved; the best wall time per
leapfrog step of each over the repeats, the spread (best to worst) and the ratio.

    NUMBA_NUM_THREADS=1 python benchmarks/scheme_cost.py [N] [steps] [repeats]
"""

import sys
import tempfile
import time
import tomllib
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path[:0] = [str(ROOT)]

from toystar.schemes import REGISTRY  # noqa: E402
from toystar.simulation.initial import make_initial_state  # noqa: E402
from toystar.simulation.run import Run  # noqa: E402
from toystar.simulation.scene import dump_toml, load_scene, parse_scene  # noqa: E402


def stepper(scheme, N):
    raw = load_scene("quadrupole").raw
    raw = dict(raw, initial=dict(raw["initial"], N=N), output=dict(raw["output"], snapshot_interval=0.0, plot=False),
               effects=dict(raw["effects"], pressure=dict(raw["effects"]["pressure"], scheme=scheme)))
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
    steps(5)  # compiled and warm
    return steps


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
