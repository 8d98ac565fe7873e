"""``toystar relax``: SPH's own equilibrium of a scene's star, written as a particle file.

A stretch-mapped lattice (or a random sample) sits on the analytic profile, which is not
the equilibrium of SPH's discrete forces: at rest it starts to move (the undeformed
star's "floor" of an affine comparison, docs/physics.md, "Affine toy stars"). This runs
the scene's star, without its affine start, under its own forces plus a damping
a = -nu v, and writes the damped state at rest: ``[initial] file`` of a scene that then
deforms it.
"""

import copy
import tempfile
from pathlib import Path

import numpy as np

from toystar.errors import ConfigError
from toystar.io.particles import write_particles
from toystar.simulation.driver import run_scene
from toystar.simulation.scene import load_scene


def relaxation_scene(raw, t_relax, nu):
    """The scene's tables for the relaxation: no affine start ([initial] deform,
    velocity_gradient, rotate) and no stretch, damping nu (replacing the scene's), to
    t_relax, without snapshots or figures."""
    raw = copy.deepcopy(raw)
    initial = raw.setdefault("initial", {})
    for key in ("deform", "velocity_gradient", "rotate", "stretch"):
        initial.pop(key, None)
    effects = raw.setdefault("effects", {})
    effects["damping"] = {"nu": nu}
    raw["time"] = dict(raw.get("time", {}), t_end=t_relax)
    raw["output"] = dict(raw.get("output", {}), snapshot_interval=0.0, plot=False)
    return raw


def relax(scene_ref, path, t_relax=10.0, nu=2.0):
    """Relax the scene's star (relaxation_scene) and write its particles, at rest, to
    path; returns (path, the relaxation run's summary)."""
    if not (t_relax > 0 and nu > 0):
        raise ConfigError(f"toystar relax: --time and --nu must be > 0, got {t_relax:g} and {nu:g}")
    scene = load_scene(scene_ref)
    raw = relaxation_scene(scene.raw, t_relax, nu)
    with tempfile.TemporaryDirectory(prefix="toystar-relax-") as tmp:
        result = run_scene(raw, outdir=Path(tmp) / "run")
    state = result.state
    write_particles(Path(path), state.x, np.zeros_like(state.v), state.m)
    return Path(path), result.summary
