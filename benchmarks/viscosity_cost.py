"""The cost of the artificial viscosity (docs/viscosity.md): Table 1's run
with and without [effects.viscosity], stepped in the same process, interleaved; the best
wall time per leapfrog step of each over the repeats, and the ratio.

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
    steps(20)  # compiled and warm
    return steps


def main(steps=200, repeats=7):
    plain, viscous = stepper(False), stepper(True)
    best = {"without": float("inf"), "with": float("inf")}
    for _ in range(repeats):
        best["without"] = min(best["without"], plain(steps))
        best["with"] = min(best["with"], viscous(steps))
    print(f"Table 1 (N = 1000), best of {repeats} x {steps} steps: without viscosity {1e3 * best['without']:.3f} ms "
          f"a step, with {1e3 * best['with']:.3f} ms: ratio {best['with'] / best['without']:.3f}")


if __name__ == "__main__":
    main(*(int(a) for a in sys.argv[1:3]))
