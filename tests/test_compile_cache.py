"""numba's on-disk cache of the specialised loops (toystar/physics/specialise.py): a
second process loads every copy from the cache and compiles none of them."""

import json
import os
import subprocess
import sys

import pytest

# a pair loop's row loop (a copy bound to its terms and kernel) and a kernel chain's
# link (a copy bound to the kernel's forms), run once each in a fresh process
SCRIPT = """
import json
import numpy as np
from toystar.neighbours import loops
from toystar.physics import KERNELS
from toystar.physics.kernels import _W
from toystar.physics.particles import empty_particles

n = 4
P = empty_particles(n, KERNELS["wendland_c2"], 1.0, 2.0)
P.x[:], P.y[:], P.z[:], P.m[:], P.inv_h[:] = 0.0, 0.0, 0.0, 1.0, 5.0
start = np.zeros(n, dtype=np.int64)
rows = loops.density_pass.rows_for(KERNELS["wendland_c2"])
rows(0, n, *P, start, start, np.zeros(0, dtype=np.int64), None)
w = _W(0.1, 0.2, KERNELS["wendland_c4"])
stats = [f.stats for f in (rows, _W)]
print(json.dumps({"hits": sum(sum(s.cache_hits.values()) for s in stats),
                  "misses": sum(sum(s.cache_misses.values()) for s in stats), "rho": float(P.rho[0]), "w": w}))
"""


def _run(env):
    done = subprocess.run([sys.executable, "-c", SCRIPT], capture_output=True, text=True, env=env, check=True)
    return json.loads(done.stdout.strip().splitlines()[-1])


@pytest.mark.slow
def test_a_second_process_loads_the_specialised_loops_from_the_cache(tmp_path):
    env = dict(os.environ, NUMBA_CACHE_DIR=str(tmp_path / "cache"))
    first = _run(env)
    second = _run(env)
    assert first["misses"] == 2 and first["hits"] == 0  # an empty cache: both compiled
    assert second["misses"] == 0 and second["hits"] == 2  # both loaded, none compiled
    assert second["rho"] == first["rho"] > 0.0 and second["w"] == first["w"] > 0.0
