"""The run: build the scene's effects, set up the particles, step the integrator to
t_end, and write snapshots, the final files, the plot and the summary.

Safety: every step is checked for NaN/Inf (the watchdog); on detection the run
stops, writes the last good state and raises NumericalError. SIGINT/SIGTERM finish
the current step, write ``interrupted.hdf5`` and raise Interrupted (exit 130); the
run continues with ``toystar run --resume OUTDIR``, bit for bit. The folder's
manifest (simulation/folder.py) lists every file the run writes and its phase; the
outputs after the time loop are a phase of their own that --resume completes.
"""

import json
import logging
import math
import signal
import time as wallclock
import tomllib
from dataclasses import dataclass
from pathlib import Path

import numba
import numpy as np

from toystar.analysis.diagnostics import density_error, energies, moments, second_moments
from toystar.effects import build_effects, equilibrium_profile
from toystar.effects.system import System
from toystar.errors import ConfigError, InputError, NumericalError, ToystarError
from toystar.integrators import integrator
from toystar.io.diagnostics_file import NAME as DIAGNOSTICS
from toystar.io.diagnostics_file import DiagnosticsFile, read_columns
from toystar.io.own_files import own_temp_files, remove_own
from toystar.io.particles import atomic_write, write_particles
from toystar.io.snapshots import SnapshotWriter, load_snapshot
from toystar.io.source import source_digest
from toystar.simulation.affine_start import affine_summary
from toystar.simulation.folder import (
    SCENE_COPY,
    SNAPSHOT_NAME,
    FolderLock,
    Manifest,
    check_outdir,
    claim_outdir,
    prepare_outdir,
    scene_digest,
)
from toystar.simulation.initial import MOST_STEPS, check_counts, make_initial_state
from toystar.simulation.scene import apply_overrides, dump_toml, parse_scene, scene_and_text
from toystar.simulation.timestep import check_auto_steps, choose_dt, first_non_finite, time_scales, warn_if_unstable
from toystar.state import State
from toystar.version import __version__

log = logging.getLogger("toystar")

class Interrupted(ToystarError):
    """SIGINT or SIGTERM: the current state was saved."""

    exit_code = 130


@dataclass
class RunResult:
    state: State
    outdir: Path
    summary: dict


def _output_timed(method):
    """A Run method whose wall time counts into run.output_seconds."""
    def timed(self, *args):
        t0 = wallclock.perf_counter()
        try:
            return method(self, *args)
        finally:
            self.output_seconds += wallclock.perf_counter() - t0
    timed.__doc__ = method.__doc__
    return timed


class Run:
    """One simulation of a scene into an output folder."""

    def __init__(self, scene, scene_text, outdir, progress=None):
        self.scene = scene
        self.scene_text = scene_text
        self.outdir = Path(outdir)
        try:
            self.effects = build_effects(scene.effects, scene.star)
        except ConfigError as exc:  # a parameter the effect itself found out of range
            raise ConfigError(f"{scene.source}: {exc}") from None
        self.system = System(self.effects)
        self.integrator = integrator(scene.time["integrator"])
        self.progress = progress
        self.diagnostics = DiagnosticsFile(self.outdir / DIAGNOSTICS)
        self.diagnostics_every = None  # steps between diagnostics rows, fixed for the whole run
        self.stop_signal = None
        # what the effects say of the run, and the equilibrium to compare with, which
        # the effect that knows it gives (Effect.equilibrium)
        self.attributes = self.system.attributes()
        self.profile = equilibrium_profile(scene.star, self.attributes)
        self.writer = SnapshotWriter(scene, scene_text, self.attributes)
        self.output_seconds = 0.0  # wall time in snapshots and diagnostics (_output_timed)
        self.manifest = Manifest(self.outdir, scene_digest(scene_text))  # (a resume puts the folder's here)

    def _wrote(self, name):
        """Called right after each output file (`name`, in the output folder) is written
        and closed: an extension point, a no-op here. The fault-injection tests hook it
        (tests/fault_launcher.py) to stop the process at that chosen moment."""

    # -- outputs -----------------------------------------------------------------
    @_output_timed
    def snapshot(self, state, name):
        fields, restart = {}, {}
        for effect in self.effects:
            fields.update(effect.snapshot_fields(state))
            restart.update(effect.restart_data())
        if self.diagnostics_every is not None:
            restart["diagnostics_every"] = np.int64(self.diagnostics_every)
        self.manifest.add(name)
        self.writer.write(self.outdir / name, state, fields, restart)
        self._wrote(name)

    @_output_timed
    def record(self, state):
        with np.errstate(over="ignore", invalid="ignore"):  # a run blowing up records inf
            com, momentum, outer, kinetic, rms = moments(state, with_kinetic=True)
            e = energies(state, self.effects, kinetic)
        row = {"t": state.t, "step": state.step, **{f"E_{k}": v for k, v in e.items()},
               **{f"E_lost_{k}": v for k, v in self.system.losses().items()},
               "com_x": com[0], "com_y": com[1], "com_z": com[2],
               "p_x": momentum[0], "p_y": momentum[1], "p_z": momentum[2],
               "rho_max": float(np.max(state.fields["density"])) if "density" in state.fields else math.nan,
               "r_outer": outer, "r_rms": rms, **second_moments(state.x, state.v, state.m)}
        self.diagnostics.append(row)

    def set_diagnostics_every(self, state, saved=None):
        """[output] diagnostics_every, or about 400 diagnostics rows over the run; a resumed
        run keeps the saved cadence."""
        if saved is not None:
            self.diagnostics_every = int(saved)
        elif self.scene.output["diagnostics_every"] != "auto":
            self.diagnostics_every = self.scene.output["diagnostics_every"]
        else:
            t_end = self.scene.time["t_end"]
            # (a collapsing dt is the watchdog's to stop: the cadence stays a sane integer)
            self.diagnostics_every = max(1, min(MOST_STEPS, round(t_end / (self._dt_guess(state) * 400))))

    @_output_timed
    def write_diagnostics(self):
        self.manifest.add(DIAGNOSTICS)
        self.diagnostics.write()
        self._wrote(DIAGNOSTICS)

    # -- the loop ------------------------------------------------------------------
    def _on_signal(self, signum, frame):
        self.stop_signal = signum

    def evolve(self, state):
        """Advance state to t_end, writing snapshots every snapshot_interval."""
        t_end = self.scene.time["t_end"]
        interval = self.scene.output["snapshot_interval"]
        index = int(math.floor(state.t / interval + 1e-9)) + 1 if interval > 0 else None
        backup = State(x=state.x.copy(), v=state.v.copy(), m=state.m, ids=state.ids,
                       a=state.a.copy(), t=state.t, step=state.step,
                       h=None if state.h is None else state.h.copy())
        if self.diagnostics_every is None:
            self.set_diagnostics_every(state)
        handlers = self._install_signal_handlers()
        try:
            while state.t < t_end:
                try:
                    index = self._step(state, backup, index, interval, t_end)
                except (ArithmeticError, np.linalg.LinAlgError) as exc:  # an overflow numba or Python raised
                    self._numerical_failure(state, backup, -1, f"{exc.__class__.__name__} ({exc}) in the step",
                                            kind="overflow")
        finally:
            for signum, handler in handlers.items():
                signal.signal(signum, handler)

    def _step(self, state, backup, index, interval, t_end):
        """One step, its diagnostics, snapshot and signal check; returns the next snapshot's index."""
        snap_t = self._snapshot_time(index, interval, t_end)
        target = min(snap_t, t_end)
        dt = choose_dt(self.scene, self.effects, state)
        if not (0.0 < dt < math.inf) or (t_end - state.t) / dt > MOST_STEPS:
            self._time_step_failure(state, dt)
        # land exactly on the target when within round-off of one step (t accumulates
        # round-off over many steps, which must not cost a sliver of an extra step)
        landing = target - state.t <= dt * (1.0 + 1e-6)
        if landing:
            dt = target - state.t
        # the integrator copies x and v into the backup in its first pass (backup.a
        # is recomputed from x on a failure) and checks them in its last
        backup.t, backup.step = state.t, state.step
        bad = self.integrator(state, self.system, dt, backup)
        state.step += 1
        state.t = target if landing else state.t + dt
        if bad >= 0:
            self._numerical_failure(state, backup, bad)
        self.system.after_step(state, dt)
        if state.step % self.diagnostics_every == 0:
            self.record(state)
            self.check_energies(state, backup)
        if self.progress is not None:
            self.progress.update(state)
        if landing and index is not None and target == snap_t:
            # the history first: a run killed between the two resumes from the
            # previous snapshot and takes the rows up to it
            self.write_diagnostics()
            self.snapshot(state, f"snapshot_{index:04d}.hdf5")
            index += 1
        if self.stop_signal is not None:
            self.write_diagnostics()
            self.snapshot(state, "interrupted.hdf5")
            raise Interrupted(f"stopped by signal {signal.Signals(self.stop_signal).name} at "
                              f"t = {state.t:.6g} (step {state.step}); state saved to "
                              f"{self.outdir / 'interrupted.hdf5'}; continue with "
                              f"'toystar run --resume {self.outdir}'")
        return index

    @staticmethod
    def _snapshot_time(index, interval, t_end):
        """The time of snapshot `index` (inf without snapshots); one that misses t_end by
        round-off only (3 x 0.2 = 0.6000000000000001) is taken at t_end."""
        if index is None:
            return math.inf
        t = index * interval
        return t_end if abs(t - t_end) <= 1e-9 * interval else t

    def stop_if_signalled(self, state, written):
        """Between two final outputs: a SIGINT/SIGTERM received stops here."""
        if self.stop_signal is not None:
            raise Interrupted(f"stopped by signal {signal.Signals(self.stop_signal).name} after the time loop "
                              f"reached t = {state.t:.6g}, while writing the final outputs ({written} written); "
                              f"complete them with 'toystar run --resume {self.outdir}'")

    def _dt_guess(self, state):
        dt = choose_dt(self.scene, self.effects, state)
        return dt if dt > 0 and math.isfinite(dt) else self.scene.time["t_end"] / 100

    def _install_signal_handlers(self):
        handlers = {}
        try:
            for signum in (signal.SIGINT, signal.SIGTERM):
                handlers[signum] = signal.signal(signum, self._on_signal)
        except ValueError:  # not the main thread: leave signals alone
            pass
        return handlers

    def _numerical_failure(self, state, backup, bad, what=None, recorded=False, kind="non-finite value (NaN/Inf)"):
        """Stop on a blow-up in the step just taken: particle `bad`'s x, v or a, or `what`
        (a non-finite energy); the state before the step is the last good one."""
        # the effects' fields belong to the failed step: recompute them for the good state
        # (an overflow that raised may raise again there: the snapshot then lacks them)
        try:
            self.system.accelerate(backup)
        except (ArithmeticError, np.linalg.LinAlgError):
            pass
        backup.fields = dict(backup.fields)
        self.snapshot(backup, "last_good.hdf5")
        if not recorded:
            try:
                self.record(state)  # the blow-up itself, for the record
            except (ArithmeticError, np.linalg.LinAlgError):
                pass
        self.write_diagnostics()
        where = (f"particle id {state.ids[bad]} (position {state.x[bad].tolist()})" if what is None
                 else what)
        if what is None and all(np.all(np.isfinite(q[bad])) for q in (state.x, state.v, state.a)):
            # the kick's check found a square past the float range: its energy overflowed
            kind = "overflowing value (x^2 or v^2 past the float range, so its energy)"
        raise NumericalError(
            f"{kind} at step {state.step}, t = {state.t:.6g}, {where}; last good state "
            f"(t = {backup.t:.6g}, step {backup.step}) saved to {self.outdir / 'last_good.hdf5'}")

    def check_energies(self, state, backup):
        """The watchdog on the energies of the row just recorded: a term that overflowed
        (finite positions and velocities whose squares or sums do not fit in a float)
        stops the run like a NaN in x; `backup` is the state before the last step (None
        after the time loop: the run's last snapshot is then the last good state)."""
        row = self.diagnostics.rows[-1]
        bad = [k for k, v in row.items() if k.startswith("E_") and not math.isfinite(v)]
        if not bad:
            return
        if backup is not None:
            self._numerical_failure(state, backup, -1, f"{bad[0]} = {row[bad[0]]} (every position, velocity and "
                                    f"acceleration finite)", recorded=True)
        self.write_diagnostics()
        raise NumericalError(f"non-finite value (NaN/Inf) at step {state.step}, t = {state.t:.6g}, "
                             f"{bad[0]} = {row[bad[0]]}; the last snapshot holds the last good state")

    def _time_step_failure(self, state, dt):
        """Stop when the time step is not a positive finite number, or so small that t_end
        is out of reach (a collapsing Courant step is a blow-up too): the current state is
        the last good one."""
        scales = time_scales(self.effects, state)
        term = min(scales, key=scales.get) if scales else "the scene's dt"
        self.snapshot(state, "last_good.hdf5")
        self.write_diagnostics()
        why = ("not a positive finite number" if not (0.0 < dt < math.inf) else
               f"{(self.scene.time['t_end'] - state.t) / dt:.3g} steps from t_end, more than {MOST_STEPS:.0e}")
        raise NumericalError(
            f"time step dt = {dt:g} at step {state.step}, t = {state.t:.6g}: {why} (set by {term}); "
            f"last good state saved to {self.outdir / 'last_good.hdf5'}")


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
            run, state = _set_up(scene, text, outdir, progress, regenerate)
    except (ArithmeticError, np.linalg.LinAlgError) as exc:
        # values each in its range whose combination overflows (h = 1e300, K = 1e300 ...)
        raise ConfigError(f"{scene.source}: the scene's values overflow the floating-point range while setting up "
                          f"the run ({exc.__class__.__name__}: {exc}); bring [star], [initial] and the effects' "
                          f"parameters nearer to 1") from None
    prepare_outdir(run.outdir)
    with FolderLock(run.outdir):  # one writer at a time, from the scene copy to the summary
        claim_outdir(run.outdir, overwrite)
        # the snapshots the run will write, listed at once: a rewrite of the manifest per
        # snapshot would cost about a millisecond each (the scheduling rounds t_end /
        # interval down, one more name is listed than can be written)
        every = scene.output["snapshot_interval"]
        run.manifest.snapshots = int(math.floor(scene.time["t_end"] / every + 1e-9)) + 2 if every else 1
        run.manifest.add(SCENE_COPY, DIAGNOSTICS)
        with atomic_write(run.outdir / SCENE_COPY) as tmp:
            tmp.write_text(text)
        run.record(state)
        run.snapshot(state, "snapshot_0000.hdf5")
        return _finish(run, state, plot, started)


def _set_up(scene, text, outdir, progress, regenerate=False):
    """The run and its initial state, checked: everything that can fail on the input
    comes before the first byte of output."""
    state = make_initial_state(scene, regenerate)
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
    return run, state


def resume_run(outdir, progress=None, plot=None):
    """Continue the run in outdir from its latest snapshot (interrupted.hdf5 included)."""
    started = wallclock.perf_counter()
    outdir = Path(outdir)
    scene_path = outdir / SCENE_COPY
    if not scene_path.exists():
        raise InputError(f"{outdir}: no {SCENE_COPY} here; not a toystar output folder")
    # before anything is read or cleaned: a run still writing here owns its files
    with FolderLock(outdir):
        return _resume(outdir, scene_path, progress, plot, started)


def _resume(outdir, scene_path, progress, plot, started):
    try:
        text = scene_path.read_text()
        raw = tomllib.loads(text)
    except (OSError, UnicodeDecodeError, tomllib.TOMLDecodeError) as exc:
        raise InputError(f"{scene_path}: cannot read the scene copy ({exc})") from None
    manifest = Manifest.load(outdir)
    if manifest is not None and manifest.scene_sha256 != scene_digest(text):
        raise InputError(f"{scene_path}: not the scene the run in {outdir} started with (its digest differs "
                         f"from {outdir / manifest.path.name}'s); put the original back to resume")
    if manifest is None:  # a folder of an older toystar: its files by name
        names = [p.name for p in outdir.iterdir()]
        numbers = [int(m[1]) for m in map(SNAPSHOT_NAME.fullmatch, names) if m]
        files = [SCENE_COPY, DIAGNOSTICS, *(n for n in ("final.hdf5", "final.dat", "summary.json",
                                                         "interrupted.hdf5") if n in names)]
        manifest = Manifest(outdir, scene_digest(text), "done" if "summary.json" in names else "running", files,
                            max(numbers) + 1 if numbers else 0)
    for stale in own_temp_files(outdir, manifest.lists):  # half-written files of a killed run (only toystar's)
        stale.unlink()
    # final.hdf5 is written only when the time loop is done (killed at once, the phase
    # may still say "running")
    finishing = manifest.has("final.hdf5")
    if finishing:
        if manifest.phase == "done" and all(manifest.has(n) for n in ("summary.json", "final.dat")):
            t_end = parse_scene(raw, str(scene_path)).time["t_end"]
            raise InputError(f"{outdir}: the run already reached t_end = {t_end:g} and wrote its outputs; "
                             f"nothing to resume (run it again with --overwrite)")
        paths = [outdir / "final.hdf5"]  # the time loop is done: only the outputs after it are left
        manifest.phase = "finishing"
    else:
        manifest.phase = "running"  # (a "done" run whose final files were removed runs its end again)
        paths = manifest.snapshot_paths() + ([outdir / "interrupted.hdf5"] if manifest.has("interrupted.hdf5")
                                             else [])
    # only this scene's snapshots (a folder may hold files of an earlier, different run)
    snaps = [s for s in (load_snapshot(p) for p in paths)
             if isinstance(s.params.get("scene_toml"), str) and s.params["scene_toml"] == text]
    if not snaps:
        raise InputError(f"{outdir}: no snapshot of the scene in {SCENE_COPY} to resume from (the run stopped "
                         f"before its first: start it again with --overwrite)")
    snap = max(snaps, key=lambda s: (s.time, s.step))
    # the original scene's name, so the title and every output match the uninterrupted run
    scene = parse_scene(raw, str(snap.params.get("scene_source", scene_path)))
    # a snapshot at t_end without final.hdf5 (the disk filled as it was written): the
    # run goes on from there to its final outputs, as if interrupted after that snapshot
    state = State(x=snap["Coordinates"], v=snap["Velocities"], m=snap["Masses"],
                  ids=snap["ParticleIDs"], t=snap.time, step=snap.step, h=snap.fields.get("smoothing_length"))
    run = Run(scene, text, outdir, progress)
    run.manifest = manifest
    run.writer.box_size = snap.box_size  # the same box as the snapshots before (None: a new one)
    run.system.prepare(state)
    try:
        for effect in run.effects:
            effect.restore(snap.restart, state, snap.fields)
        saved_every = snap.restart.get("diagnostics_every")
        if saved_every is not None and not 1 <= int(saved_every) <= MOST_STEPS:
            raise ValueError(f"diagnostics_every = {saved_every}")
    except (ValueError, TypeError, KeyError, IndexError) as exc:  # restart data toystar did not write
        raise InputError(f"{snap.path}: its Toystar/RestartData cannot restart the run ({str(exc)[:200]})") from None
    run.system.accelerate(state)
    run.system.after_step(state, 0.0)
    run.set_diagnostics_every(state, saved_every)
    run.diagnostics.take_back(snap.step)
    if finishing:
        log.info("completing the final outputs of %s from final.hdf5 (t = %g, step %d)", outdir, snap.time,
                 snap.step)
    else:
        log.info("resuming %s from %s (t = %g, step %d)", outdir, Path(snap.path).name, snap.time, snap.step)
    return _finish(run, state, plot, started)


def _finish(run, state, plot, started):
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
    run.manifest.add("final.hdf5", "final.dat", "summary.json", *(["radial_density.png"] if density_plot else []),
                     *(["diagnostics.png"] if plot else []))
    clock = wallclock.perf_counter
    start = clock()
    if run.manifest.phase == "running":
        run.write_diagnostics()  # the whole history before the state that ends it
        run.snapshot(state, "final.hdf5")
        run.manifest.set_phase("finishing")
    run.stop_if_signalled(state, "final.hdf5")
    write_particles(out / "final.dat", state.x, state.v, state.m,
                    state.fields.get("density"), state.fields.get("pressure"))
    run._wrote("final.dat")
    run.stop_if_signalled(state, "final.dat")
    seconds = {"final.hdf5, final.dat": clock() - start}
    if density_plot:
        start = clock()
        from toystar.figures.plots import radial_density_plot
        x, rho, title = state.x, state.fields["density"], run.scene.title
        if "affine_A_end" in summary:  # a deformed star: mapped back by the ODE's A(t), xi = A^-1 x, rho det A
            from toystar.analysis.affine import undeformed
            x, rho = undeformed(x, state.m, rho, np.array(summary["affine_A_end"]))
            title += " (ρ det A at |A⁻¹x|)"
        radial_density_plot(out / "radial_density.png", x, state.m, rho,
                            run.scene.star, run.profile, state.t, title,
                            summary.get("density_rms_error"))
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
