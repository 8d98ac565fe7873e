"""The run: build the scene's effects, set up the particles, step the integrator to
t_end, and write snapshots, the final files, the plot and the summary.

Safety: every step is checked for NaN/Inf (the watchdog); on detection the run
stops, writes the last good state and raises NumericalError. SIGINT/SIGTERM finish
the current step, write ``interrupted.hdf5`` and raise Interrupted (exit 130); the
run continues with ``toystar run --resume OUTDIR``, bit for bit. The folder's
manifest (simulation/folder.py) lists every file the run writes and its phase; the
outputs after the time loop are a phase of their own that --resume completes.

The entry point (run_scene, and resume_run from simulation/resume.py); the Run and
its outputs are in simulation/run.py, the time loop in time_loop.py, the watchdog and
signals in watchdog.py, the summary and final outputs in final_outputs.py.
"""

import logging
import math
import time as wallclock
import tomllib
from pathlib import Path

import numpy as np

from toystar.analysis.diagnostics import energies
from toystar.errors import ConfigError, NumericalError
from toystar.io.diagnostics_file import NAME as DIAGNOSTICS
from toystar.io.particles import atomic_write
from toystar.io.xdmf import SERIES
from toystar.simulation.final_outputs import finish_run
from toystar.simulation.folder import (
    SCENE_COPY,
    FolderLock,
    check_claim,
    check_outdir,
    claim_outdir,
    prepare_outdir,
)
from toystar.simulation.initial import check_counts, initial_state
from toystar.simulation.resume import resume_run
from toystar.simulation.run import Run, RunResult
from toystar.simulation.scene import apply_overrides, dump_toml, parse_scene, scene_and_text
from toystar.simulation.timestep import check_auto_steps, first_non_finite, warn_if_unstable
from toystar.simulation.watchdog import Interrupted

__all__ = ["Interrupted", "Run", "RunResult", "resume_run", "run_scene"]

log = logging.getLogger("toystar")


def run_scene(scene_ref, outdir=None, progress=None, plot=None, overwrite=False, overrides=(), regenerate=False):
    """Run a scene from its initial conditions. scene_ref is a scene file, a built-in
    scene's name, or a scene dict (the TOML tables as Python dicts); `overrides`, the
    "KEY=VALUE" texts of ``--set`` on a file's tables. A folder that holds another run
    is refused, unless `overwrite`: its files are removed first. `regenerate`: draw the
    [initial] file anew even where it exists."""
    started = wallclock.perf_counter()
    if isinstance(scene_ref, dict):
        text = dump_toml(apply_overrides(scene_ref, overrides))
        scene = parse_scene(tomllib.loads(text), "<scene>")
    else:
        scene, text = scene_and_text(scene_ref, overrides)
    log.debug("read the scene %s (%s)%s", scene.source, scene.title,
              f" with --set {', '.join(overrides)}" if overrides else "")
    outdir = Path(outdir or scene.output["dir"])
    check_outdir(outdir)
    check_counts(scene)
    try:
        # an overflow is the checks' to report (below, and the watchdog's in the loop), in
        # one line, not numpy's warning with its source line
        with np.errstate(over="ignore", invalid="ignore", divide="ignore"):
            run, state, write_particle_file = _set_up(scene, text, outdir, progress, regenerate)
    except (ArithmeticError, np.linalg.LinAlgError) as exc:
        # values each in its range whose combination overflows (h = 1e300, K = 1e300 ...)
        raise ConfigError(f"{scene.source}: the scene's values overflow the floating-point range while setting up "
                          f"the run ({exc.__class__.__name__}: {exc}); bring [star], [initial] and the effects' "
                          f"parameters nearer to 1") from None
    # every refusal comes before the first write: the folder's, then the [initial] file
    check_claim(run.outdir, overwrite)
    if write_particle_file is not None:
        write_particle_file()
    prepare_outdir(run.outdir)
    with FolderLock(run.outdir):  # one writer at a time, from the scene copy to the summary
        claim_outdir(run.outdir, overwrite)
        # the snapshots the run will write, listed at once: a rewrite of the manifest per
        # snapshot would cost about a millisecond each (the scheduling rounds t_end /
        # interval down, one more name is listed than can be written)
        every = scene.output["snapshot_interval"]
        run.manifest.snapshots = int(math.floor(scene.time["t_end"] / every + 1e-9)) + 2 if every else 1
        run.manifest.add(SCENE_COPY, DIAGNOSTICS, SERIES)
        with atomic_write(run.outdir / SCENE_COPY) as tmp:
            tmp.write_text(text)
        run.record(state)
        run.snapshot(state, "snapshot_0000.hdf5")
        return finish_run(run, state, plot, started)


def _set_up(scene, text, outdir, progress, regenerate=False):
    """The run, its initial state and what writes its [initial] file (None where none is
    to be written), checked: everything that can fail on the input comes before the
    first byte of output."""
    state, write_particle_file = initial_state(scene, regenerate)
    log.debug("initial state: %d particles (%s)", state.n, scene.initial["file"] or "drawn in memory")
    run = Run(scene, text, outdir, progress)
    run.system.prepare(state)
    log.debug("the first force: the effects %s (numba loads the compiled kernels, or compiles them)",
              ", ".join(scene.effects) or "none")
    run.system.accelerate(state)
    run.system.after_step(state, 0.0)
    bad = first_non_finite(state)
    if bad >= 0:
        raise NumericalError(f"the initial state already has a non-finite position, velocity or "
                             f"acceleration (particle id {state.ids[bad]}): check [star], the "
                             f"effects' parameters and the particle file")
    with np.errstate(over="ignore", invalid="ignore"):
        e = energies(state, run.effects)
    bad_energy = [k for k, v in e.items() if not math.isfinite(v)]
    if bad_energy:
        raise NumericalError(f"the initial state's {bad_energy[0]} energy is {e[bad_energy[0]]} (every position, "
                             f"velocity and acceleration finite, but too large to square or sum): check "
                             f"[star], the effects' parameters and the particle file")
    warn_if_unstable(scene, run.effects, state)
    check_auto_steps(scene, run.effects, state)
    run.set_diagnostics_every(state)
    return run, state, write_particle_file

