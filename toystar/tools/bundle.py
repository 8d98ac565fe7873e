"""``toystar bundle OUTDIR``: the email submission of a run, one zip file.

It holds, under one top folder: SUMMARY.txt (generated: the parameters, lambda, wall
time, density error, the file list), the run's scene (scene.toml), its results
(final.dat, final.hdf5, summary.json, diagnostics.csv), its figures (drawn if
missing; the animation if one was made), the initial particle file when it is found
and matches the run's first snapshot, and source/: the toystar package, mk_ini.py
and pyproject.toml, so ``pip install ./source`` installs the code that ran.

The code that ran is checked, not assumed: every run records the digest of its
source (summary.json ``source_digest``), and the bundle refuses to pack source whose
digest differs (rerun the run, or pass allow_changed_source to pack it anyway, marked
as changed in SUMMARY.txt).
"""

import datetime
import logging
import zipfile
from pathlib import Path

import numpy as np

from toystar.analysis.report import affine_line, density_error_line, energy_line, lambda_line
from toystar.errors import InputError
from toystar.io.particles import atomic_write, read_particles
from toystar.io.snapshots import load_snapshot
from toystar.io.source import digest_on_disk, package_files, project_files
from toystar.simulation.folder import Manifest
from toystar.simulation.run_folder import RunFolder, check_tool_output
from toystar.version import __version__

log = logging.getLogger("toystar")

EMAIL_LIMIT = 5_000_000  # bytes: what mail servers commonly accept
RESULTS = {
    "scene.toml": "the parameters of the run (the scene file; toystar run scene.toml repeats it)",
    "summary.json": "the run's summary: steps, wall time, lambda, density error, energies",
    "final.dat": "final state: x y z vx vy vz m rho p, one particle per line",
    "final.hdf5": "final state, SWIFT HDF5 layout (swiftsimio, yt, pynbody, h5py)",
    "diagnostics.csv": "energies, centre of mass, momentum, max density, outer radius over time",
    "radial_density.png": "radial density of the final state against the analytic profile",
    "diagnostics.png": "the diagnostics over time",
    "animation.gif": "movie of the run (toystar animate)",
    "animation.mp4": "movie of the run (toystar animate)",
}


def _fmt(value):
    if isinstance(value, float):
        return f"{value:.10g}"
    return str(value)


def initial_file(folder):
    """The scene's initial particle file if it can be found (relative to the current
    folder, as the run read it) and holds the run's initial positions; else None and
    the reason."""
    name = folder.scene.initial.get("file")
    if name is None:
        return None, "generated from the scene's [[initial.bodies]] (no particle file)"
    path = Path(name)
    if not path.is_file():
        return None, f"{name} not found from here (the run reads it relative to its working folder)"
    first = folder.path / "snapshot_0000.hdf5"
    if not folder.has(first.name):
        return None, f"{name} not packed: no snapshot_0000.hdf5 to check it against"
    x, _, _ = read_particles(path)
    x0 = load_snapshot(first)["Coordinates"]
    if x.shape != x0.shape or not np.allclose(x, x0, rtol=1e-12, atol=1e-14):
        return None, f"{name} not packed: it no longer holds the run's initial positions"
    return path, None


def summary_text(folder, summary, files, initial_note, source_note, has_pyproject=True):
    """SUMMARY.txt: what ran and what came out, readable in an email client."""
    scene = folder.scene
    star = scene.star
    lines = [f"toystar run '{scene.title}': SPH toy star (polytrope, linear gravity, damping)",
             (f"bundled {datetime.datetime.now(datetime.UTC):%Y-%m-%d %H:%M} UTC from "
              f"{folder.path}"), "",
             "Parameters (scene.toml)",
             (f"  star: n = {_fmt(star['n'])} (gamma = {_fmt(scene.gamma)}), K = {_fmt(star['K'])}, "
              f"R = {_fmt(star['R'])}, M = {_fmt(star['M'])}")]
    if scene.initial.get("file") is not None:
        lines.append(f"  particles: N = {summary['N']} from {scene.initial['file']}")
    else:
        lines.append(f"  particles: N = {summary['N']} in {len(scene.bodies)} generated "
                     f"bod{'y' if len(scene.bodies) == 1 else 'ies'}")
    time = scene.time
    lines.append(f"  time: t_end = {_fmt(time['t_end'])}, dt = {_fmt(time['dt'])}"
                 + (f" (courant {_fmt(time['courant'])})" if time["dt"] == "auto" else "")
                 + f", integrator {time['integrator']}")
    for name, values in scene.effects.items():
        body = ", ".join(f"{k} = {_fmt(v)}" for k, v in values.items())
        lines.append(f"  effect {name}: {body or 'no parameters'}")
    lam = lambda_line(summary)
    if lam is not None:
        lines.append(f"  {lam}")
    lines += ["", f"Result at t = {summary['t']:g} after {summary['steps']} steps",
              (f"  wall time: {summary['compute_seconds']:.3f} s for the time loop "
               f"({summary.get('steps_this_run', summary['steps'])} steps, N = {summary['N']})")]
    if "density_rms_error" in summary:
        lines.append(f"  {density_error_line(summary)}")
        lines.append(f"  max particle density {summary['central_density']:.4g}")
    if affine_line(summary) is not None:
        lines.append(f"  {affine_line(summary)}")
    lines.append(f"  outer radius {summary['outer_radius']:.4g} (R = {_fmt(star['R'])})")
    lines.append(f"  {energy_line(summary)}")
    lines += ["", (f"Code: toystar {summary.get('code_version', __version__)}, source sha256 "
                   f"{summary.get('source_digest', 'not recorded')}"), f"  {source_note}",
              f"  initial particles: {initial_note}",
              "  reproduce (in this folder): " + ("pip install ./source && toystar run scene.toml"
                                                   if has_pyproject else
                                                   "PYTHONPATH=source python -m toystar run scene.toml"),
              "",
              "Files"]
    width = max(len(name) for name, _, _ in files)
    for name, size, what in files:
        lines.append(f"  {name:<{width}}  {size / 1024:8.1f} KiB  {what}")
    return "\n".join(lines) + "\n"


def make_bundle(outdir, path=None, allow_changed_source=False):
    """Write the submission zip of the run in outdir (default OUTDIR/toystar_submission.zip).
    Returns (path, size in bytes)."""
    folder = RunFolder(outdir)
    path = Path(path) if path is not None else folder.path / "toystar_submission.zip"
    # not a file the bundle packs, nor one of the run's
    packed = [source for _, source in package_files() + project_files()]
    if folder.scene.initial.get("file") is not None:
        packed.append(Path(folder.scene.initial["file"]))
    check_tool_output(path, products=("toystar_submission.zip",), inputs=packed)
    summary = folder.summary()
    folder.final_path()
    recorded = summary.get("source_digest")
    now = digest_on_disk()
    if recorded is None:
        source_note = "source/ is the code installed at bundling (this run did not record its digest)"
    elif recorded == now:
        source_note = "source/ is the code that ran (its digest matches the run's)"
    elif allow_changed_source:
        source_note = (f"WARNING: source/ is NOT the code that ran: it changed since the run "
                       f"(digest now {now})")
        log.warning("%s: the toystar source changed since this run; packing the changed source",
                    folder.path)
    else:
        raise InputError(f"{folder.path}: the toystar source changed since this run (digest "
                         f"{recorded[:12]}... then, {now[:12]}... now): rerun it so the bundle holds "
                         "the code that made the results, or pass --allow-changed-source")
    # a figure missing (a run with plot = false; a scene without density has no radial plot,
    # and the redraw draws what the run's files allow)
    initial, initial_note = initial_file(folder)  # (read, and so refused, before a figure is drawn)
    if not all(folder.has(name) for name in ("diagnostics.png", "radial_density.png")):
        from toystar.simulation.run_folder import redraw_run_figures
        redraw_run_figures(folder.path)

    top = f"toystar-{folder.scene.title}".replace(" ", "_").replace("/", "_")
    folder.manifest = Manifest.load(folder.path)  # with the figures just drawn
    members = [(name, folder.path / name, what) for name, what in RESULTS.items() if folder.has(name)]
    if initial is not None:
        members.append((initial.name, initial, "the initial particle file the run read"))
        initial_note = f"{initial.name} (checked against snapshot_0000.hdf5)"
    for name, source in package_files() + project_files():
        members.append((f"source/{name}", source, ""))
    files = [(name, src.stat().st_size, what) for name, src, what in members if what]
    source_bytes = sum(src.stat().st_size for name, src, what in members if not what)
    extra = [name for name, _ in project_files()]
    files.append(("source/", source_bytes, "the toystar package" + "".join(f", {n}" for n in extra)))
    text = summary_text(folder, summary, files, initial_note, source_note, "pyproject.toml" in extra)

    folder.register(path)
    with atomic_write(path) as tmp, zipfile.ZipFile(tmp, "w", compression=zipfile.ZIP_DEFLATED) as zf:
        zf.writestr(f"{top}/SUMMARY.txt", text)
        for name, source, _ in members:
            zf.write(source, f"{top}/{name}")
    size = path.stat().st_size
    if size > EMAIL_LIMIT:
        largest = max(members, key=lambda m: m[1].stat().st_size)
        log.warning("%s is %.1f MB, more than many mail servers accept (5 MB); the largest "
                    "member is %s (%.1f MB)", path, size / 1e6, largest[0],
                    largest[1].stat().st_size / 1e6)
    return path, size
