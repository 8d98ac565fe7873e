"""The Python API, for notebooks and scripts: ``toystar.run``, ``toystar.load`` and
``toystar.view``.

    import toystar
    result = toystar.run("params.toml")        # a scene file, a built-in scene's name,
                                               # a dict of the TOML tables, or a Scene
    result.summary["density_rms_error"]        # what summary.json holds
    result.state.x, result.state.fields["density"]
    snap = toystar.load(result.paths["final"]) # a snapshot, centred on the star
    toystar.view(result.outdir)                # the run in 3D in a browser: view.html

Nothing is printed unless asked (``progress=True`` draws the progress bar on stderr);
bad input raises the same one-line ``toystar.errors.ToystarError`` the command line
prints.
"""

import os
from dataclasses import dataclass
from pathlib import Path

from toystar import environment
from toystar.errors import ConfigError
from toystar.io.snapshots import load_snapshot
from toystar.simulation.driver import run_scene
from toystar.simulation.progress import ProgressBar
from toystar.simulation.run import RunResult
from toystar.simulation.runtime import numba_threads
from toystar.simulation.scene import Scene


@dataclass
class Result:
    """A finished run: its final ``state`` (x, v, m, h, fields), its ``summary``
    (summary.json as a dict), its output folder and the files it wrote (``paths``)."""

    state: object
    summary: dict
    outdir: Path
    paths: dict

    @classmethod
    def of(cls, result: RunResult):
        out = Path(result.outdir)
        named = {"final": "final.hdf5", "final_dat": "final.dat", "summary": "summary.json",
                 "diagnostics": "diagnostics.csv", "scene": "scene.toml",
                 "radial_density_plot": "radial_density.png", "diagnostics_plot": "diagnostics.png"}
        from toystar.simulation.folder import Manifest

        manifest = Manifest.load(out)
        paths = {key: out / name for key, name in named.items() if manifest.has(name)}
        paths["snapshots"] = manifest.snapshot_paths()
        return cls(result.state, result.summary, out, paths)


def run(scene="params.toml", outdir=None, progress=False, plot=None, overwrite=False, threads=None,
        regenerate=False):
    """Run a scene from its initial conditions and return a [`Result`][toystar.api.Result].

    Args:
        scene (str | os.PathLike | dict | Scene): a scene file (`"params.toml"`), a built-in
            scene's name (`"harmonic"`), a dict of its TOML tables, or a
            [`Scene`][toystar.simulation.scene.Scene].
        outdir (str | os.PathLike | None): the output folder (default: the scene's `[output] dir`).
        progress (bool): draw the progress bar on stderr.
        plot (bool | None): draw the figures (default: the scene's `[output] plot`).
        overwrite (bool): replace a run already in outdir (without it, such a folder is refused).
        threads (int | None): numba threads for this run, 1 to the number of cores (default: all
            cores while they are free, one while other processes keep them busy; the count
            is put back afterwards, and `summary["threads"]` records it).
        regenerate (bool): draw the `[initial] file` anew even where it exists (without it, a
            file made with other values than the scene's stops the run).

    Raises:
        toystar.errors.ToystarError: bad input (a `ConfigError` for the scene, an
            `InputError` for a file), with the one line the command line prints."""
    environment.check()
    if isinstance(scene, Scene):
        scene = scene.raw
    # what a notebook may pass: numpy scalars and arrays in a dict are the numbers they
    # hold, None leaves a key at its default (dump_toml); anything else is refused here
    if not isinstance(scene, (str, os.PathLike, dict)):
        raise ConfigError(f"scene must be a scene file, a built-in scene's name, a dict of its tables or a Scene, "
                          f"got {scene!r} ({type(scene).__name__})")
    if outdir is not None and not isinstance(outdir, (str, os.PathLike)):
        raise ConfigError(f"outdir must be a folder name (a string or a path), got {outdir!r}")
    bar = ProgressBar() if progress else None
    with numba_threads(threads):
        return Result.of(run_scene(scene, outdir=outdir, progress=bar, plot=plot, overwrite=overwrite,
                                   regenerate=regenerate))


def load(path, centred=True):
    """A snapshot (``snapshot_NNNN.hdf5``, ``final.hdf5``) in numpy: ``snap["Density"]``,
    ``snap.time``, ``snap.star``, ``snap.lam``, ``snap.profile`` (the analytic equilibrium);
    with ``centred`` (the default) its positions are relative to the particles' centre of
    mass (``snap.centre`` says where that lies in the file), and ``snap.r`` is each particle's radius."""
    snap = load_snapshot(path)
    return snap.centred() if centred else snap


def view(outdir, output=None, field=None, max_points=20_000) -> Path:
    """Write a run's 3D view, one self-contained HTML page that a browser opens with no
    network (``toystar view OUTDIR``): the particles coloured by `field`, a time slider
    over the snapshots, and the radial profile against the analytic equilibrium. Needs
    plotly (``pip install 'toystar[view]'``).

    Args:
        outdir (str | os.PathLike): the run's output folder.
        output (str | os.PathLike | None): the HTML file to write (default: `OUTDIR/view.html`).
        field (str | None): what colours the particles: `"density"` (the default, or `"speed"`
            in a scene without SPH), `"pressure"`, `"smoothing_length"`, `"sound_speed"`,
            `"internal_energy"`, `"speed"`, ...
        max_points (int): the most particles drawn (a larger run is shown as a fixed random
            subset of them, said on the page).

    Returns:
        pathlib.Path: the file written.

    Raises:
        toystar.errors.ToystarError: the folder is not a run's, the field is not in its
            snapshots, or plotly is not installed."""
    from toystar.tools.view import view as write_view

    return write_view(outdir, output, field, max_points)
