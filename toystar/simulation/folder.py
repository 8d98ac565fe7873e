"""A finished run's output folder, read back: its scene, snapshots, summary and the
derived constants (lambda, the damping rate) that the figures, the animation and the
bundle need."""

import json
import os
import tomllib
from functools import cached_property
from pathlib import Path

import h5py

from toystar.effects import build_effects
from toystar.errors import ConfigError, InputError
from toystar.io.diagnostics_file import read_columns
from toystar.io.snapshots import load_snapshot
from toystar.simulation.scene import parse_scene


def check_outdir(outdir):
    """Fail early, writing nothing, when the output folder cannot be made: its nearest
    existing ancestor is not a folder (prepare_outdir then tries a real write)."""
    path = Path(outdir)
    existing = next((p for p in (path, *path.absolute().parents) if p.exists()), None)
    if existing is not None and not existing.is_dir():
        raise ConfigError(f"{path}: output folder cannot be created ({existing} is not a folder)")


def prepare_outdir(outdir):
    """Create the output folder; a folder that cannot be written is a one-line error."""
    outdir = Path(outdir)
    try:
        outdir.mkdir(parents=True, exist_ok=True)
        probe = outdir / ".toystar-write-test"
        probe.write_text("")
        probe.unlink()
    except OSError as exc:
        raise ConfigError(f"{outdir}: output folder cannot be written ({exc.strerror or exc})") from None
    return outdir


SCENE_COPY = "scene.toml"  # the scene that ran, copied into its output folder
LOCK = ".toystar.lock"  # held by the one run or resume that writes into the folder


class FolderLock:
    """Ownership of an output folder while a run or a resume writes into it: an
    exclusive flock on outdir/.toystar.lock, which holds the owner's PID. The kernel
    drops the lock when its process ends however it ends (SIGKILL included), so a lock
    left by a killed run never blocks its resume. A second writer gets a one-line
    refusal naming the holder."""

    def __init__(self, outdir):
        self.path = Path(outdir) / LOCK
        self._file = None

    def __enter__(self):
        try:
            import fcntl
        except ImportError:  # not POSIX: no lock (the folder is the user's to share)
            return self
        self._file = open(self.path, "a+")  # noqa: SIM115 - held until __exit__
        try:
            fcntl.flock(self._file, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            self._file.seek(0)
            holder = self._file.read().strip() or "unknown"
            self._file.close()
            self._file = None
            raise ConfigError(f"{self.path.parent}: output folder in use by another toystar run "
                              f"(PID {holder}); wait for it to end, or choose another folder (-o)") from None
        self._file.seek(0)
        self._file.truncate()
        self._file.write(f"{os.getpid()}\n")
        self._file.flush()
        return self

    def __exit__(self, *exc):
        if self._file is not None:
            self._file.close()  # closing drops the flock
            self._file = None
        return False


class RunFolder:
    """An output folder of ``toystar run``; every problem is an InputError naming it."""

    def __init__(self, outdir):
        self.path = Path(outdir)
        if not self.path.is_dir():
            raise InputError(f"{self.path}: no such output folder")
        self.scene_path = self.path / SCENE_COPY
        if not self.scene_path.is_file():
            raise InputError(f"{self.path}: no {SCENE_COPY} here; not a toystar output folder")
        _ = self.scene  # a scene copy that cannot be read or parsed fails here, before any tool writes

    @cached_property
    def scene_text(self):
        try:
            return self.scene_path.read_text()
        except (OSError, UnicodeDecodeError) as exc:
            raise InputError(f"{self.scene_path}: cannot read the scene copy ({exc})") from None

    @cached_property
    def scene(self):
        try:
            raw = tomllib.loads(self.scene_text)
        except tomllib.TOMLDecodeError as exc:
            raise InputError(f"{self.scene_path}: invalid TOML: {exc}") from None
        return parse_scene(raw, str(self.scene_path))

    @cached_property
    def effects(self):
        return build_effects(self.scene.effects, self.scene.star)

    @property
    def profile(self):
        """The run's analytic equilibrium (as its effects determine it), or None."""
        from toystar.physics.polytrope import equilibrium_profile

        attributes = {}
        for effect in self.effects:
            attributes.update(effect.attributes())
        return equilibrium_profile(self.scene.star, attributes)

    @property
    def drag_rate(self):
        return sum(e.drag_rate for e in self.effects)

    def snapshot_paths(self):
        """snapshot_*.hdf5 in order, then final.hdf5 (if present)."""
        paths = sorted(self.path.glob("snapshot_*.hdf5"))
        final = self.path / "final.hdf5"
        return paths + ([final] if final.is_file() else [])

    def snapshots(self):
        """The snapshots in time order, final.hdf5 included only when it is later than
        the last numbered one (it usually repeats it)."""
        snaps = [load_snapshot(p) for p in self.snapshot_paths()]
        snaps.sort(key=lambda s: (s.time, s.step))
        unique = []
        for snap in snaps:
            if unique and snap.step == unique[-1].step:
                continue
            unique.append(snap)
        return unique

    def _finished_file(self, name):
        """The path of a file a run writes only when it finishes."""
        path = self.path / name
        if not path.is_file():
            raise InputError(f"{self.path}: no {name}; the run has not finished "
                             f"(continue it with 'toystar run --resume {self.path}')")
        return path

    def final_path(self):
        return self._finished_file("final.hdf5")

    def summary(self):
        path = self._finished_file("summary.json")
        try:
            return json.loads(path.read_text())
        except json.JSONDecodeError as exc:
            raise InputError(f"{path}: not valid JSON ({exc})") from None


def redraw_run_figures(outdir):
    """Draw a finished run's figures again from its files: radial_density.png from
    final.hdf5 and diagnostics.png from diagnostics.csv. Returns the paths written."""
    # matplotlib is imported where a figure is drawn: a run that draws none (or only at
    # its end) does not pay for it at start-up
    from toystar.figures.plots import diagnostics_plot, snapshot_radial_plot

    folder = RunFolder(outdir)
    written = []
    final = folder.final_path()
    with h5py.File(final, "r") as f:
        has_density = "Density" in f["PartType0"]
    if has_density:  # the scene computed a density field
        written.append(snapshot_radial_plot(final, folder.path / "radial_density.png"))
    diag = folder.path / "diagnostics.csv"
    if diag.is_file():
        diagnostics_plot(folder.path / "diagnostics.png", read_columns(diag), folder.scene.star,
                         folder.profile, folder.drag_rate, folder.scene.title)
        written.append(folder.path / "diagnostics.png")
    return written
