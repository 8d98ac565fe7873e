"""Why a Verlet skin does or does not pay at N particles: how far the particles move
per step in units of h, and the time loop's CPU time with the automatic skin against
fixed skins, alternating.

    NUMBA_NUM_THREADS=1 python benchmarks/list_motion.py [N] [STEPS] [SKINS] [ROUNDS]
    NUMBA_NUM_THREADS=1 python benchmarks/list_motion.py 100000 30 auto,0.1,0.25 1

The scene is the bench's scaling scene (Table 1 at N particles, h = 0.2 (1000/N)^(1/3),
the mk_ini ball, dt = 0.01, no snapshots). A list of skin s (a fraction of h) stays
valid while 2 d_max <= s h (toystar/neighbours/verlet.py), so when the fastest
particle moves d_max per step no skin below 2 d_max / h outlives a step. The times
are CPU seconds of the time loop alone (time.process_time, so a loaded machine
disturbs them less than wall time, not at all never): run with one thread.
"""

import statistics
import sys
import tempfile
import time

import numpy as np

import toystar.neighbours.verlet as verlet
from toystar.simulation.driver import run_scene
from toystar.simulation.time_loop import TimeLoop


def _scene(n, steps, skin):
    return {"title": "list motion", "star": {"n": 1.0, "K": 0.1, "R": 0.75, "M": 2.0},
            "initial": {"N": n, "seed": 42}, "time": {"t_end": 0.01 * steps, "dt": 0.01, "integrator": "leapfrog"},
            "output": {"dir": tempfile.mkdtemp(), "snapshot_interval": 0.0, "plot": False},
            "effects": {"pressure": {"h": 0.2 * (1000.0 / n) ** (1.0 / 3.0), "kernel": "cubic_spline", "skin": skin},
                        "linear_gravity": {"lambda": "auto"}, "damping": {"nu": 0.1}}}


def _loop_cpu(n, steps, skin):
    """(CPU seconds of the time loop, list builds) of one run."""
    seconds = {}
    evolve = TimeLoop.evolve

    def timed(self, state):
        c0 = time.process_time()
        evolve(self, state)
        seconds["loop"] = time.process_time() - c0

    TimeLoop.evolve = timed
    try:
        summary = run_scene(_scene(n, steps, skin)).summary
    finally:
        TimeLoop.evolve = evolve
    return seconds["loop"], summary.get("neighbour_list_builds")


def motion(n, steps):
    """Per step since the last build: the largest, 99.9 % and median displacement / h."""
    rows = []
    update = verlet.VerletList.update

    def probed(self, x, h, m, step=0):
        if self.x_ref is not None and self.x_ref.shape == x.shape and step == self.built_at + 1:
            d = np.sqrt(((x - self.x_ref) ** 2).sum(axis=1)) / self.h_max
            rows.append((step, d.max(), np.quantile(d, 0.999), np.median(d), self.skin / self.h_max))
        return update(self, x, h, m, step)

    verlet.VerletList.update = probed
    try:
        _loop_cpu(n, steps, "auto")
    finally:
        verlet.VerletList.update = update
    return rows


def main(argv):
    n = int(argv[1]) if len(argv) > 1 else 100_000
    steps = int(argv[2]) if len(argv) > 2 else 30
    skins = argv[3].split(",") if len(argv) > 3 else ["auto", "0.1", "0.25"]
    rounds = int(argv[4]) if len(argv) > 4 else 1
    print(f"N = {n}: one step's displacement (in h) of the lists built a step before, auto skin")
    for step, dmax, d999, dmed, skin in motion(n, steps)[:: max(1, steps // 10)]:
        print(f"  step {step:4d}: largest {dmax:.3f}, 99.9 % {d999:.3f}, median {dmed:.3f}; skin {skin:.3f} h")
    runs = {s: [] for s in skins}
    for s in skins:  # warm: each skin's loops loaded once
        _loop_cpu(n, 2, s if s == "auto" else float(s))
    for _ in range(rounds):
        for s in skins:
            runs[s].append(_loop_cpu(n, steps, s if s == "auto" else float(s)))
    for s in skins:
        cpu = [r[0] for r in runs[s]]
        per = statistics.median(cpu) / (steps * n) * 1e9
        print(f"  skin {s:>5}: time loop {statistics.median(cpu):.3f} s CPU (best {min(cpu):.3f}) over {steps} "
              f"steps, {per:.0f} ns a particle-step, {runs[s][0][1]} list builds")


if __name__ == "__main__":
    main(sys.argv)
