"""The initial particles of a scene: a particle file (created with the course's
mk_ini logic if it does not exist) or generated bodies."""

import logging
import math
from pathlib import Path

import numpy as np

from toystar.io.particles import read_particles, write_particles
from toystar.physics.polytrope import sample_ball
from toystar.state import State

log = logging.getLogger("toystar")


def make_initial_state(scene):
    """The particles of [initial]: a particle file (created with the mk_ini logic if
    it does not exist) or generated bodies."""
    if scene.initial["file"] is not None:
        path = Path(scene.initial["file"])
        if not path.exists():
            x, v, m = sample_ball(scene.initial["N"], scene.star["R"], scene.star["M"],
                                  scene.initial["seed"])
            path.parent.mkdir(parents=True, exist_ok=True)
            write_particles(path, x, v, m)
            log.info("created %s: N = %d uniform in a ball of R = %g, M = %g, seed %d "
                     "(as mk_ini.py does)", path, len(m), scene.star["R"], scene.star["M"],
                     scene.initial["seed"])
        x, v, m = read_particles(path)
        if not math.isclose(m.sum(), scene.star["M"], rel_tol=1e-6):
            log.warning("%s: total particle mass %.6g differs from [star] M = %g", path,
                        m.sum(), scene.star["M"])
    else:
        parts = []
        for body in scene.bodies:
            xb, vb, mb = sample_ball(body.N, body.R, body.M, body.seed)
            if body.centre:
                xb -= np.sum(mb[:, None] * xb, axis=0) / np.sum(mb)
            parts.append((xb + np.array(body.offset), vb + np.array(body.velocity), mb))
        x, v, m = (np.concatenate(p) for p in zip(*parts))
    return State(x=x, v=v, m=m, ids=np.arange(1, len(m) + 1))
