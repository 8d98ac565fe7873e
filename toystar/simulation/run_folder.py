"""A finished run's folder read back (RunFolder): its scene, snapshots, summary and the
derived constants (lambda, the damping rate) that the figures, the animation and the
bundle need; and the check that a tool's output is none of the run's own files."""

import json
import tomllib
from functools import cached_property
from pathlib import Path

from toystar.effects import build_effects
from toystar.errors import ConfigError, InputError
from toystar.io.diagnostics_file import read_columns
from toystar.io.output_names import check_folder_of, check_name
from toystar.io.snapshots import load_snapshot
from toystar.simulation.folder import (
    KNOWN_NAME,
    LOCK,
    MANIFEST,
    OPTIONAL_SUMMARY,
    SCENE_COPY,
    SNAPSHOT_NAME,
    SUMMARY_TYPES,
    FolderLock,
    Manifest,
)
from toystar.simulation.scene import parse_scene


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
        # the run's own list of its files; a folder of an older toystar has none, and its
        # files are found by name as they were then
        self.manifest = Manifest.load(self.path)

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
        from toystar.effects import equilibrium_profile

        attributes = {}
        for effect in self.effects:
            attributes.update(effect.attributes())
        return equilibrium_profile(self.scene.star, attributes)

    @property
    def drag_rate(self):
        return sum(e.drag_rate for e in self.effects)

    def has(self, name):
        """The run wrote `name` and it is there."""
        if self.manifest is not None:
            return self.manifest.has(name)
        return (self.path / name).is_file()

    def register(self, path):
        """List a file a tool (animate, bundle, plot) is about to write into the folder as
        the run's, so that --overwrite removes it with the run; refused while a run writes
        here (the lock)."""
        path = Path(path)
        if self.manifest is None or not KNOWN_NAME.fullmatch(path.name) \
                or path.absolute().parent != self.path.absolute():
            return
        with FolderLock(self.path):
            self.manifest = Manifest.load(self.path) or self.manifest
            self.manifest.add(path.name)

    def snapshot_paths(self):
        """The run's snapshot_NNNN.hdf5 in order, then final.hdf5 (if present)."""
        if self.manifest is not None:
            paths = self.manifest.snapshot_paths()
        else:
            paths = sorted(p for p in self.path.glob("snapshot_*.hdf5") if SNAPSHOT_NAME.fullmatch(p.name))
        return paths + ([self.path / "final.hdf5"] if self.has("final.hdf5") else [])

    def snapshots(self, paths=None):
        """The snapshots (of `paths`, default all of them) in time order, final.hdf5
        included only when it is later than the last numbered one (it usually repeats it)."""
        snaps = [load_snapshot(p) for p in (self.snapshot_paths() if paths is None else paths)]
        snaps.sort(key=lambda s: (s.time, s.step))
        unique = []
        for snap in snaps:
            if unique and snap.step == unique[-1].step:
                continue
            unique.append(snap)
        return unique

    @property
    def finished(self):
        """The run reached t_end and wrote its outputs (a folder without a manifest: its
        summary.json is there)."""
        return self.manifest.phase == "done" if self.manifest is not None else self.has("summary.json")

    def _finished_file(self, name):
        """The path of a file a run writes only when it finishes."""
        path = self.path / name
        finished = self.manifest is None or self.manifest.phase == "done"
        if not finished or not self.has(name):
            raise InputError(f"{self.path}: {'no ' + name + '; ' if not self.has(name) else ''}the run has not "
                             f"finished (continue it with 'toystar run --resume {self.path}')")
        return path

    def final_path(self):
        return self._finished_file("final.hdf5")

    def summary(self):
        path = self._finished_file("summary.json")
        try:
            summary = json.loads(path.read_text())
        except (OSError, UnicodeDecodeError, ValueError, RecursionError) as exc:
            raise InputError(f"{path}: not valid JSON ({exc})") from None
        if not isinstance(summary, dict):
            raise InputError(f"{path}: not a toystar summary (a JSON object)")
        for key, kinds in SUMMARY_TYPES.items():
            value = summary.get(key)
            if key in OPTIONAL_SUMMARY and value is None:
                continue
            if isinstance(value, bool) or not isinstance(value, kinds):
                raise InputError(f"{path}: not a toystar summary ({key} = {str(value)[:60]!r}, not "
                                 f"{' or '.join(k.__name__ for k in kinds)})")
        if "density_rms_error" in summary:  # reported together
            missing = [k for k in ("density_max_error", "density_error_radius", "central_density") if k not in summary]
            if missing:
                raise InputError(f"{path}: not a toystar summary (density_rms_error without {missing[0]})")
        energy = summary["energy"]
        if "total" not in energy or not all(isinstance(v, (int, float)) and not isinstance(v, bool)
                                            for v in energy.values()):
            raise InputError(f"{path}: not a toystar summary (energy must map its terms, total among them, to "
                             f"numbers)")
        return summary


def check_tool_output(path, products=(), inputs=()):
    """Refuse (InputError) a file for plot, animate or bundle to write that is one of
    the files it reads (`inputs`) or a file of a run: the manifest, the lock, or a name
    the manifest of the run folder it lands in lists (without a manifest, one of
    toystar's output names), unless it is one of the tool's own `products`, which it
    may write again; or a name with a control character. The path is taken as given and
    as its links resolve."""
    check_name(path, "-o")
    check_folder_of(path, "-o")
    path = Path(path)
    for target in {path.parent.resolve() / path.name, path.resolve()}:
        for given in inputs:
            if Path(given).resolve() == target:
                raise InputError(f"{path}: is the input {given}; give another file to write")
        folder, name = target.parent, target.name
        if name in products or not ((folder / SCENE_COPY).exists() or (folder / MANIFEST).exists()):
            continue
        try:
            manifest = Manifest.load(folder)
        except InputError:
            manifest = None
        ours = name in (MANIFEST, LOCK, SCENE_COPY) or (manifest.lists(name) if manifest is not None
                                                        else bool(KNOWN_NAME.fullmatch(name)))
        if ours:
            raise InputError(f"{path}: is a file of the run in {folder}; give another file to write")


def snapshot_deformation(snapshot_path):
    """A(t) at a toystar snapshot's time for a deformed (affine) star, from the scene the
    snapshot records (Parameters/scene_toml), or None: how `toystar plot SNAPSHOT` draws
    such a star against its own equilibrium."""
    from toystar.simulation.affine_start import deformation_at

    snap = load_snapshot(snapshot_path)
    text = snap.params.get("scene_toml")
    if text is None:
        return None
    try:
        scene = parse_scene(tomllib.loads(str(text)), f"{snapshot_path}: Parameters/scene_toml")
    except (tomllib.TOMLDecodeError, ConfigError):
        return None  # another version's scene: the plot is the undeformed one, as before
    return deformation_at(scene, snap.time)


def redraw_run_figures(outdir):
    """Draw a finished run's figures again from its files: radial_density.png from
    final.hdf5 and diagnostics.png from diagnostics.csv. Returns the paths written."""
    # matplotlib is imported where a figure is drawn: a run that draws none (or only at
    # its end) does not pay for it at start-up
    from toystar.figures.plots import diagnostics_plot, snapshot_radial_plot
    from toystar.simulation.affine_start import deformation_at

    folder = RunFolder(outdir)
    written = []
    final = folder.final_path()
    # every file read (and found malformed) before the first figure is drawn
    density = "Density" in load_snapshot(final)  # the scene computed a density field
    columns = read_columns(folder.path / "diagnostics.csv") if folder.has("diagnostics.csv") else None
    if density:
        folder.register(folder.path / "radial_density.png")
        written.append(snapshot_radial_plot(final, folder.path / "radial_density.png",
                                            deformation_at(folder.scene, load_snapshot(final).time)))
    if columns is not None:
        folder.register(folder.path / "diagnostics.png")
        diagnostics_plot(folder.path / "diagnostics.png", columns, folder.scene.star,
                         folder.profile, folder.drag_rate, folder.scene.title)
        written.append(folder.path / "diagnostics.png")
    return written
