"""After the time loop: the run's summary and its final outputs (the history,
final.hdf5, final.dat, the figures, summary.json), a phase of its own that --resume
completes."""

import json
import logging
import signal
import time as wallclock

import numba
import numpy as np

from toystar.analysis.diagnostics import density_error, energies, moments
from toystar.io.diagnostics_file import NAME as DIAGNOSTICS
from toystar.io.diagnostics_file import read_columns
from toystar.io.own_files import remove_own
from toystar.io.particles import atomic_write, write_particles
from toystar.io.source import source_digest
from toystar.io.xdmf import FINAL, entry_of_file, series_text
from toystar.simulation.affine_start import affine_summary
from toystar.simulation.run import RunResult
from toystar.version import __version__

log = logging.getLogger("toystar")


def finish_run(run, state, plot, started):
    """The time loop and the final outputs; `started`, when the run's call began (the
    summary's set_up_seconds: the scene, the initial state, its first force, which
    loads the compiled loops, and the first snapshot)."""
    scene = run.scene
    t0, cpu0 = wallclock.perf_counter(), wallclock.process_time()
    steps0, split0, output0 = state.step, run.system.time_split(), run.output_seconds
    # SIGINT/SIGTERM stop the time loop after a step, and the final outputs between two
    # files: either way what is written is complete and --resume goes on from it
    handlers = run._install_signal_handlers()
    try:
        log.debug("the time loop: t = %g to %g, dt = %s with %s", state.t, scene.time["t_end"], scene.time["dt"],
                  scene.time["integrator"])
        if run.progress is not None:
            run.progress.start(state.t, scene.time["t_end"])
        try:
            with np.errstate(over="ignore", invalid="ignore", divide="ignore"):  # the watchdog's to report
                run.evolve(state)
        finally:
            if run.progress is not None:
                run.progress.close()
        compute, compute_cpu = wallclock.perf_counter() - t0, wallclock.process_time() - cpu0
        if not run.diagnostics.rows or run.diagnostics.rows[-1]["step"] != state.step:
            run.record(state)
            run.check_energies(state, None)
        split = {what: seconds - split0[what] for what, seconds in run.system.time_split().items()}
        split["snapshots and diagnostics"] = run.output_seconds - output0
        summary = summarize(run, state, compute, state.step - steps0, split)
        summary["compute_cpu_seconds"] = compute_cpu  # all threads; on a busy machine, the work done
        summary["set_up_seconds"] = t0 - started
        write_final(run, state, summary, scene.output["plot"] if plot is None else plot)
    finally:
        for signum, handler in handlers.items():
            signal.signal(signum, handler)
    return RunResult(state, run.outdir, summary)


def summarize(run, state, compute, steps, split=None):
    split = dict(split or {})
    scene = run.scene
    e = energies(state, run.effects)
    com, momentum, outer = moments(state)
    summary = {
        "scene": scene.title, "N": state.n, "t": state.t, "steps": state.step,
        "steps_this_run": steps, "compute_seconds": compute,
        "integrator": scene.time["integrator"], "dt": scene.time["dt"],
        # the step actually taken, on average over the whole run ("auto", and the steps
        # that land on snapshot times, make it differ from the scene's dt)
        "dt_used": state.t / state.step if state.step else None,
        "effects": list(scene.effects), "lambda": run.attributes.get("lambda"), "h": run.attributes.get("h"),
        "energy": e, "centre_of_mass": com.tolist(), "momentum": momentum.tolist(),
        "outer_radius": outer, "force_passes": run.system.force_passes, "threads": numba.get_num_threads(),
        "code_version": __version__, "source_digest": source_digest(),
    }
    for effect in run.effects:
        summary.update(effect.summary_entries(state))
    if split:  # where the time loop went: the effects' passes, the outputs, and the rest
        split["integrator passes and Python"] = max(0.0, compute - sum(split.values()))
        summary["time_split"] = split
    if "density" in state.fields and run.profile is not None:  # an equilibrium to compare with
        r_max = 0.8 * run.profile.radius
        rms, mx = density_error(state.x, state.m, state.fields["density"], run.profile, r_max)
        summary.update(density_rms_error=rms, density_max_error=mx, density_error_radius=r_max)
    # a deformed start: its I(t) against the ODE, its density against the affine solution's
    summary.update(affine_summary(scene, run.diagnostics.rows, state, run.profile))
    return summary


def write_final(run, state, summary, plot):
    """The outputs after the time loop, a resumable phase: the history and final.hdf5
    first, then the manifest's phase "finishing"; from there --resume loads final.hdf5
    and writes the rest again (the same bytes), and a stop between two files loses
    nothing. The phase is "done" with the last file. summary.json, the last, gets the
    wall seconds each of the others took (final_outputs_seconds; a figure's include
    importing matplotlib, when it is the first)."""
    out = run.outdir
    density_plot = plot and "density" in state.fields and run.profile is not None
    run.manifest.add("final.hdf5", FINAL, "final.dat", "summary.json",
                     *(["radial_density.png"] if density_plot else []), *(["diagnostics.png"] if plot else []))
    clock = wallclock.perf_counter
    start = clock()
    if run.manifest.phase == "running":
        run.write_diagnostics()  # the whole history before the state that ends it
        run.snapshot(state, "final.hdf5")
        run.manifest.set_phase("finishing")
    run.stop_if_signalled(state, "final.hdf5")
    # final.hdf5's sidecar, and the series with it (read back: a resume that completes
    # the outputs did not write it)
    final = entry_of_file(out / "final.hdf5")
    with atomic_write(out / FINAL) as tmp:
        tmp.write_text(series_text([final]))
    run._wrote(FINAL)
    run.write_series(final)
    run.stop_if_signalled(state, FINAL)
    write_particles(out / "final.dat", state.x, state.v, state.m,
                    state.fields.get("density"), state.fields.get("pressure"))
    run._wrote("final.dat")
    run.stop_if_signalled(state, "final.dat")
    seconds = {"final.hdf5, final.dat": clock() - start}
    if density_plot:
        start = clock()
        from toystar.figures.plots import radial_density_plot
        radial_density_plot(out / "radial_density.png", state.x, state.m, state.fields["density"],
                            run.scene.star, run.profile, state.t, run.scene.title,
                            summary.get("density_rms_error"), summary.get("affine_A_end"))
        run._wrote("radial_density.png")
        seconds["radial_density.png"] = clock() - start
        run.stop_if_signalled(state, "radial_density.png")
    if plot:
        start = clock()
        from toystar.figures.plots import diagnostics_plot
        diagnostics_plot(out / "diagnostics.png", read_columns(out / DIAGNOSTICS),
                         run.scene.star, run.profile, run.system.drag_rate, run.scene.title)
        run._wrote("diagnostics.png")
        seconds["diagnostics.png"] = clock() - start
        run.stop_if_signalled(state, "diagnostics.png")
    summary["final_outputs_seconds"] = seconds
    log.debug("final outputs in %s: %s", out, ", ".join(f"{what} ({t:.3f} s)" for what, t in seconds.items()))
    with atomic_write(out / "summary.json") as tmp:
        tmp.write_text(json.dumps(summary, indent=2) + "\n")
    run._wrote("summary.json")
    interrupted = out / "interrupted.hdf5"
    if run.manifest.lists(interrupted.name):
        remove_own(interrupted)
    run.manifest.files.discard(interrupted.name)
    run.manifest.set_phase("done")
