"""``toystar relax``: SPH's own equilibrium of a scene's star, written as a particle file.

A stretch-mapped lattice (or a random sample) sits on the analytic profile, which is not
the equilibrium of SPH's discrete forces: at rest it starts to move (the undeformed
star's "floor" of an affine comparison, docs/physics.md, "Affine toy stars"). This runs
the scene's star, without its affine start, under its own forces plus a damping
a = -nu v, and writes the damped state at rest: ``[initial] file`` of a scene that then
deforms it.
"""

import copy
import math
import tempfile
from pathlib import Path

import numpy as np

from toystar.errors import ConfigError, NumericalError
from toystar.io.output_names import check_file_to_write
from toystar.io.particles import write_particles
from toystar.simulation.driver import Interrupted, run_scene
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


def relax(scene_ref, path, t_relax=10.0, nu=2.0, overwrite=False):
    """Relax the scene's star (relaxation_scene) and write its particles, at rest, to
    path; returns (path, the relaxation run's summary). `path` may not be the scene
    file or its [initial] file, nor, unless `overwrite`, another existing file: all
    checked before the relaxation runs."""
    for name, value in (("--time", t_relax), ("--nu", nu)):
        if not (math.isfinite(value) and value > 0):
            raise ConfigError(f"toystar relax: {name} must be a finite number > 0, got {value:g}")
    scene = load_scene(scene_ref)
    inputs = [Path(scene.source)] + ([Path(scene.initial["file"])] if scene.initial["file"] is not None else [])
    check_file_to_write(path, "-o", inputs=inputs, overwrite=overwrite)
    raw = relaxation_scene(scene.raw, t_relax, nu)
    with tempfile.TemporaryDirectory(prefix="toystar-relax-") as tmp:
        try:
            result = run_scene(raw, outdir=Path(tmp) / "run")
        except (Interrupted, NumericalError) as exc:
            # the run's advice (--resume, last_good.hdf5) names the temporary folder, removed
            # on the way out: there is nothing to resume or read
            what = str(exc).split(";")[0]
            raise type(exc)(f"toystar relax {scene.source}: the relaxation stopped ({what}); nothing was written "
                            f"and there is nothing to resume: run the relax again") from None
    state = result.state
    write_particles(Path(path), state.x, np.zeros_like(state.v), state.m)
    return Path(path), result.summary
