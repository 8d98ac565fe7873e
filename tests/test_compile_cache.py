"""numba's on-disk cache of the generated pair passes (toystar/compile/pair_passes.py)
and of the kernels' specialised copies (toystar/compile/specialise.py): a second
process loads every one from the cache and compiles none of them."""

import json
import os
import subprocess
import sys

import pytest

# a pass composed from two terms and a kernel chain's link, run once each in a fresh
# process
SCRIPT = """
import json
import numpy as np
from toystar.compile.pair_passes import empty_particles, pair_pass
from toystar.physics import KERNELS
from toystar.physics.kernels import _W
from toystar.physics.sph import DENSITY, PRESSURE_FORCE

n = 4
P = empty_particles((DENSITY, PRESSURE_FORCE), n, {"kernel": KERNELS["wendland_c2"], "K": 1.0, "gamma": 2.0})
for f in ("x", "y", "z"):
    getattr(P, f)[:] = np.arange(n) * 0.05
P.m[:], P.inv_h[:] = 1.0, 5.0
start = np.zeros(n, dtype=np.int64)
density = pair_pass((DENSITY,), P)
density.rows(0, n, *P, start, start, np.zeros(0, dtype=np.uint32))
w = _W(0.1, 0.2, KERNELS["wendland_c4"])
stats = [f.stats for f in (density.rows, _W)]
print(json.dumps({"hits": sum(sum(s.cache_hits.values()) for s in stats),
                  "misses": sum(sum(s.cache_misses.values()) for s in stats), "rho": float(P.rho[0]), "w": w}))
"""


def _run(env):
    done = subprocess.run([sys.executable, "-c", SCRIPT], capture_output=True, text=True, env=env, check=True)
    return json.loads(done.stdout.strip().splitlines()[-1])


def test_a_second_process_loads_the_pair_passes_from_the_cache(tmp_path):
    env = dict(os.environ, NUMBA_CACHE_DIR=str(tmp_path / "numba"), TOYSTAR_CACHE_DIR=str(tmp_path / "toystar"))
    first = _run(env)
    second = _run(env)
    assert first["misses"] == 2 and first["hits"] == 0  # empty caches: both compiled
    assert second["misses"] == 0 and second["hits"] == 2  # both loaded, none compiled
    assert second["rho"] == first["rho"] > 0.0 and second["w"] == first["w"] > 0.0
    assert len(list((tmp_path / "toystar" / "pair_passes").glob("*.py"))) == 1  # the one generated source


# the chunked dispatch (toystar/compile/chunked.py) of an elementwise pass, of a pass
# that returns the first row found and of a generated pair pass, each run in parallel
CHUNKED = """
import json
import numpy as np
from toystar.integrators.passes import _kick
from toystar.compile.pair_passes import empty_particles, pair_pass
from toystar.parallel import PARALLEL_MIN_PARTICLES, PARALLEL_SUMS_MIN_PARTICLES
from toystar.physics import KERNELS
from toystar.physics.external import _linear, add_linear_force
from toystar.physics.sph import DENSITY

n = PARALLEL_MIN_PARTICLES
x = np.random.default_rng(1).random((n, 3))
a = np.zeros((n, 3))
add_linear_force(a, x, 2.0)
bad = _kick(x, np.zeros((n, 3)), a, 1.0, 0.5)
m = PARALLEL_SUMS_MIN_PARTICLES
P = empty_particles((DENSITY,), m, {"kernel": KERNELS["wendland_c2"], "K": 1.0, "gamma": 2.0})
for f in ("x", "y", "z", "m", "inv_h"):
    getattr(P, f)[:] = 1.0
none = np.zeros(m, dtype=np.int64)
density = pair_pass((DENSITY,), P)
density._loop(*P, none, none, np.zeros(0, dtype=np.uint32))
stats = [f.stats for loop in (_linear, _kick, density._loop) for f in (loop.rows, loop.parallel)]
print(json.dumps({"hits": sum(sum(s.cache_hits.values()) for s in stats),
                  "misses": sum(sum(s.cache_misses.values()) for s in stats),
                  "a": float(a.sum()), "rho": float(P.rho.sum()), "bad": int(bad)}))
"""


@pytest.mark.slow
def test_a_second_process_loads_the_chunked_loops_from_the_cache(tmp_path):
    env = dict(os.environ, NUMBA_CACHE_DIR=str(tmp_path / "numba"), TOYSTAR_CACHE_DIR=str(tmp_path / "toystar"))
    runs = []
    for _ in range(2):
        done = subprocess.run([sys.executable, "-c", CHUNKED], capture_output=True, text=True, env=env, check=True)
        runs.append(json.loads(done.stdout.strip().splitlines()[-1]))
    first, second = runs
    assert first["misses"] == 6 and first["hits"] == 0  # empty caches: each row loop and its chunks compiled
    assert second["misses"] == 0 and second["hits"] == 6  # all loaded, none compiled
    assert second["a"] == first["a"] < 0.0 and second["rho"] == first["rho"] > 0.0
    assert second["bad"] == first["bad"] == -1
