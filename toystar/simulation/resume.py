"""--resume: a run's output folder continued from its latest snapshot (interrupted.hdf5
included), or its final outputs completed from final.hdf5, bit for bit as the
uninterrupted run."""

import logging
import time as wallclock
import tomllib
from pathlib import Path

from toystar.errors import InputError
from toystar.io.diagnostics_file import NAME as DIAGNOSTICS
from toystar.io.own_files import own_temp_files
from toystar.io.snapshots import load_snapshot
from toystar.io.xdmf import entry_of_file
from toystar.simulation.final_outputs import finish_run
from toystar.simulation.folder import SCENE_COPY, SNAPSHOT_NAME, FolderLock, Manifest, scene_digest
from toystar.simulation.initial import MOST_STEPS
from toystar.simulation.run import Run
from toystar.simulation.scene import parse_scene
from toystar.state import State

log = logging.getLogger("toystar")


def resume_run(outdir, progress=None, plot=None):
    """Continue the run in outdir from its latest snapshot (interrupted.hdf5 included).
    Every refusal (another writer, a scene copy or snapshot toystar did not write, a
    finished run) comes before the first write, the folder's lock included."""
    started = wallclock.perf_counter()
    outdir = Path(outdir)
    scene_path = outdir / SCENE_COPY
    if not scene_path.exists():
        raise InputError(f"{outdir}: no {SCENE_COPY} here; not a toystar output folder")
    lock = FolderLock(outdir)
    lock.check_free()  # a run still writing here owns its files: refused before anything is read
    seen = _folder_state(outdir)
    prepared = _prepare(outdir, scene_path, progress)
    with lock:
        if _folder_state(outdir) != seen:  # another writer came and went between the checks and the lock
            raise InputError(f"{outdir}: the run's files changed while the resume read them; resume again")
        run, state, manifest = prepared
        for stale in own_temp_files(outdir, manifest.lists):  # half-written files of a killed run (only toystar's)
            stale.unlink()
        return finish_run(run, state, plot, started)


def _folder_state(outdir):
    """What a writer changes in the folder: its manifest's and scene copy's bytes."""
    found = []
    for name in ("manifest.json", SCENE_COPY):
        try:
            found.append((outdir / name).read_bytes())
        except OSError:
            found.append(None)
    return found


def _prepare(outdir, scene_path, progress):
    """The Run and state to continue, every file read and checked; nothing written."""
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
    # the series so far, as the snapshots on disk are: the next snapshot's sidecar then
    # lists what the uninterrupted run's would
    run.series = [entry_of_file(p) for p in manifest.snapshot_paths()]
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
    if snap.step == 0 and not run.diagnostics.rows:  # killed before its first diagnostics.csv: the t = 0 row
        run.record(state)
    if finishing:
        log.info("completing the final outputs of %s from final.hdf5 (t = %g, step %d)", outdir, snap.time,
                 snap.step)
    else:
        log.info("resuming %s from %s (t = %g, step %d)", outdir, Path(snap.path).name, snap.time, snap.step)
    return run, state, manifest
