"""A scene stepped in this process, for the benchmarks that time one step of several
variants interleaved (viscosity_cost.py, scheme_cost.py)."""

import tempfile
import time
import tomllib

from toystar.simulation.initial import make_initial_state
from toystar.simulation.run import Run
from toystar.simulation.scene import dump_toml, parse_scene


def timed_steps(raw, warm):
    """steps(n): the wall time per step of n more steps of the scene `raw` (a scene's
    tables), its state carried over from call to call; `warm` steps are run first, so
    the kernels are compiled and loaded before the first timing."""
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
    steps(warm)
    return steps
