"""A run's output folder: who may write it (FolderLock), and what in it is the run's and
how far the run got (Manifest, claim_outdir). The folder read back is
simulation/run_folder.py."""

import errno
import hashlib
import json
import os
import re
import stat
import tempfile
from pathlib import Path

from toystar.errors import ConfigError, InputError
from toystar.io.output_names import check_name
from toystar.io.own_files import NOFOLLOW, regular_files, remove_own
from toystar.simulation.initial import MOST_SNAPSHOTS
from toystar.version import __version__


def check_outdir(outdir):
    """Fail early, writing nothing, when the output folder cannot be made: a name with a
    control character, a nearest existing ancestor that is not a folder or cannot be
    written (prepare_outdir then tries a real write)."""
    check_name(outdir, "output folder")
    path = Path(outdir)
    existing = next((p for p in (path, *path.absolute().parents) if p.exists()), None)
    if existing is not None and not existing.is_dir():
        raise ConfigError(f"{path}: output folder cannot be created ({existing} is not a folder)")
    if existing is not None and not os.access(existing, os.W_OK | os.X_OK):
        raise ConfigError(f"{path}: output folder cannot be written ({existing} is not writable)")


def check_claim(outdir, overwrite):
    """Refuse as claim_outdir would, removing and writing nothing: the folder held by
    another writer, or holding another run without `overwrite`."""
    if Path(outdir).is_dir():
        FolderLock(outdir).check_free()
        _files_to_replace(outdir, overwrite)


def prepare_outdir(outdir):
    """Create the output folder; a folder that cannot be written is a one-line error."""
    outdir = Path(outdir)
    try:
        outdir.mkdir(parents=True, exist_ok=True)
        # a new file of a free name (O_EXCL): a file or link already in the folder, whatever
        # its name, is never opened
        fd, probe = tempfile.mkstemp(prefix=".toystar-write-test", dir=outdir)
        os.close(fd)
        os.unlink(probe)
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
        self._acquire(fcntl)
        if os.fstat(self._file.fileno()).st_nlink == 1:  # (a file with other names is held, never written)
            self._file.seek(0)
            self._file.truncate()
            self._file.write(f"{os.getpid()}\n")
            self._file.flush()
        return self

    def _acquire(self, fcntl):
        self._file = self._open()
        try:
            fcntl.flock(self._file, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            self._file.seek(0)
            holder = self._file.read().strip() or "unknown"
            self._file.close()
            self._file = None
            raise ConfigError(f"{self.path.parent}: output folder in use by another toystar run "
                              f"(PID {holder}); wait for it to end, or choose another folder (-o)") from None

    def check_free(self):
        """Refuse as __enter__ does while another process holds the folder, writing nothing."""
        try:
            import fcntl
        except ImportError:
            return
        if self.path.exists() or self.path.is_symlink():  # (no lock file: no writer)
            self._acquire(fcntl)
            self.__exit__()

    def _open(self):
        """The lock file, opened in place, never through a link (O_NOFOLLOW). A file
        with other names too (a hard link: to a file of the user's, or a backup's made
        with cp -al) is locked but not written: the PID goes only into a file of the
        lock's own."""
        try:
            fd = os.open(self.path, os.O_RDWR | os.O_CREAT | NOFOLLOW | os.O_CLOEXEC, 0o666)
        except OSError as exc:
            if exc.errno not in (errno.ELOOP, errno.EISDIR, errno.ENXIO):
                raise
            why = "is a symbolic link" if exc.errno == errno.ELOOP else "is not a regular file"
            raise ConfigError(f"{self.path}: {why}; toystar writes its lock only into a file of its own "
                              f"(remove it, or choose another folder with -o)") from None
        if not stat.S_ISREG(os.fstat(fd).st_mode):
            os.close(fd)
            raise ConfigError(f"{self.path}: is not a regular file; toystar writes its lock only into a file of its "
                              f"own (remove it, or choose another folder with -o)")
        return os.fdopen(fd, "r+")

    def __exit__(self, *exc):
        if self._file is not None:
            self._file.close()  # closing drops the flock
            self._file = None
        return False


MANIFEST = "manifest.json"  # the run's own list of its files and how far it got
PHASES = ("running", "finishing", "done")
# every name a run (or animate, view, bundle) writes into its folder: a manifest lists only
# these, so a crafted one cannot make --overwrite remove anything else; --overwrite of a
# folder without a readable manifest (an older toystar's run, or one whose manifest was
# damaged) removes exactly these
KNOWN_NAME = re.compile(r"(snapshot_\d{4,}|final|interrupted|last_good)\.hdf5|(snapshot|final)\.xmf|final\.dat|"
                        r"scene\.toml|summary\.json|diagnostics\.(csv|png)|radial_density\.png|animation\.(gif|mp4)|"
                        r"view\.html|toystar_submission\.zip")
SNAPSHOT_NAME = re.compile(r"snapshot_(\d{4,})\.hdf5")
# the most snapshots a manifest may claim: a run lists what its scene allows at most (its
# t_end / snapshot_interval, bounded by MOST_SNAPSHOTS, and one more), a crafted count more
MOST_LISTED_SNAPSHOTS = MOST_SNAPSHOTS + 2


def scene_digest(text):
    return hashlib.sha256(text.encode()).hexdigest()


class Manifest:
    """outdir/manifest.json: the files of the one run in the folder, its scene's digest
    and its phase ("running": the time loop; "finishing": the time loop is done and
    final.hdf5 written, the other outputs pending; "done"). A name is listed before its
    file is written (files are written atomically), so every file of the run is listed
    even if a kill comes between the two; readers take the listed files that exist and
    never glob. Snapshots are listed as a count (snapshot_0000 ... of a run are
    consecutive), which keeps the manifest small at any number of them. The content
    depends only on the run, not on when it ran or whether it was resumed."""

    def __init__(self, outdir, scene_sha256, phase="running", files=(), snapshots=0):
        self.outdir = Path(outdir)
        self.path = self.outdir / MANIFEST
        self.scene_sha256 = scene_sha256
        self.phase = phase
        self.files = set(files)
        self.snapshots = snapshots

    @classmethod
    def load(cls, outdir):
        """The folder's manifest, None without one; one that is not a toystar manifest is
        an InputError naming it."""
        path = Path(outdir) / MANIFEST
        try:
            text = path.read_text()
        except FileNotFoundError:
            return None
        except (OSError, UnicodeDecodeError) as exc:
            raise InputError(f"{path}: cannot read the run's manifest ({exc})") from None
        try:
            raw = json.loads(text)
        except (ValueError, RecursionError) as exc:
            raise InputError(f"{path}: not valid JSON ({exc}); rerun the run with --overwrite, or choose another "
                             f"folder with -o") from None
        ok = (isinstance(raw, dict) and raw.get("toystar_manifest") == 1 and isinstance(raw.get("scene_sha256"), str)
              and raw.get("phase") in PHASES and type(raw.get("snapshots")) is int
              and 0 <= raw["snapshots"] <= MOST_LISTED_SNAPSHOTS
              and isinstance(raw.get("files"), list)
              and all(isinstance(f, str) and KNOWN_NAME.fullmatch(f) for f in raw["files"]))
        if not ok:
            raise InputError(f"{path}: not a toystar manifest (rerun the run with --overwrite, or choose another "
                             f"folder with -o)")
        return cls(outdir, raw["scene_sha256"], raw["phase"], raw["files"], raw["snapshots"])

    def save(self):
        from toystar.io.particles import atomic_write

        data = {"toystar_manifest": 1, "code_version": __version__, "scene_sha256": self.scene_sha256,
                "phase": self.phase, "snapshots": self.snapshots, "files": sorted(self.files)}
        with atomic_write(self.path) as tmp:
            tmp.write_text(json.dumps(data, indent=1) + "\n")

    def add(self, *names):
        """List `names` (files about to be written) as the run's; saved when one is new."""
        new = False
        for name in names:
            match = SNAPSHOT_NAME.fullmatch(name)
            if match:
                if int(match[1]) >= self.snapshots:
                    self.snapshots, new = int(match[1]) + 1, True
            elif name not in self.files:
                self.files.add(name)
                new = True
        if new:
            self.save()

    def forget(self, names):
        """Files the run removed (interrupted.hdf5 once resumed, the study's pruned snapshots)."""
        names = set(names)
        self.files -= names
        while self.snapshots and f"snapshot_{self.snapshots - 1:04d}.hdf5" in names:
            self.snapshots -= 1
        self.save()

    def set_phase(self, phase):
        self.phase = phase
        self.save()

    def names(self):
        return [f"snapshot_{k:04d}.hdf5" for k in range(self.snapshots)] + sorted(self.files)

    def lists(self, name):
        """`name` is one of the run's files (the manifest itself included)."""
        match = SNAPSHOT_NAME.fullmatch(name)
        return int(match[1]) < self.snapshots and name == f"snapshot_{int(match[1]):04d}.hdf5" if match \
            else name in self.files or name == MANIFEST

    def has(self, name):
        """Listed and present."""
        return self.lists(name) and (self.outdir / name).is_file()

    def present(self):
        """The names of the run's files that are there as regular files (links not
        followed), the manifest not included; from one listing of the folder, so that
        a count of snapshots far above those written costs nothing."""
        return sorted((n for n in regular_files(self.outdir) if n != MANIFEST and self.lists(n)),
                      key=_snapshot_order)

    def snapshot_paths(self):
        """The run's numbered snapshots that exist, in order."""
        return [self.outdir / n for n in self.present() if SNAPSHOT_NAME.fullmatch(n)]


def _snapshot_order(name):
    """Numbered snapshots first, in their order, then the other names."""
    match = SNAPSHOT_NAME.fullmatch(name)
    return (0, int(match[1]), "") if match else (1, 0, name)


def named_files(outdir):
    """The regular files in a folder without a readable manifest that bear the names
    of toystar's outputs (KNOWN_NAME), in order."""
    return sorted((n for n in regular_files(outdir) if KNOWN_NAME.fullmatch(n)), key=_snapshot_order)


def run_files(outdir):
    """What --overwrite removes: the files the manifest lists, or, in a folder without
    a manifest (an older toystar's run), toystar's own names; the manifest last (a kill
    in between leaves a manifest that still lists what is left)."""
    outdir = Path(outdir)
    manifest = Manifest.load(outdir)
    if manifest is not None:
        return [outdir / n for n in manifest.present()], manifest
    return [outdir / n for n in named_files(outdir)], None


def claim_outdir(outdir, overwrite):
    """Make outdir this run's: refused (ConfigError) when it holds another run, unless
    `overwrite`, which removes that run's files: those its manifest lists, or, where
    there is none or it is not toystar's, the files with toystar's output names (the
    refusal names them). A file of another name stays. Called with the folder's lock
    held."""
    for path in _files_to_replace(outdir, overwrite):
        remove_own(path)
    remove_own(Path(outdir) / MANIFEST)


def _files_to_replace(outdir, overwrite):
    """The files claim_outdir removes (the manifest apart), or its refusal."""
    outdir = Path(outdir)
    try:
        files, manifest = run_files(outdir)
        damaged = None
    except InputError as exc:  # a manifest.json that is not toystar's
        files, manifest, damaged = [outdir / n for n in named_files(outdir)], None, exc
    if manifest is None and not files and damaged is None:
        return []
    if not overwrite:
        names = [p.name for p in files]
        shown = ", ".join(names[:3]) + (f" and {len(names) - 3} more" if len(names) > 3 else "")
        if manifest is not None:
            raise ConfigError(f"{outdir}: output folder holds another run (scene.toml, snapshots, ...); pass "
                              f"--overwrite to replace it, 'toystar run --resume {outdir}' to continue it, or "
                              f"choose another folder (-o)")
        if damaged is None:
            raise ConfigError(f"{outdir}: output folder holds files named as toystar's outputs ({shown}) but no "
                              f"{MANIFEST} that says they are a run's; pass --overwrite to remove them and run, "
                              f"'toystar run --resume {outdir}' to continue them as a run, or choose another "
                              f"folder (-o)")
        raise ConfigError(f"{outdir}: output folder holds a {MANIFEST} that is not toystar's"
                          + (f" and files named as toystar's outputs ({shown})" if names else "")
                          + f"; pass --overwrite to remove {'them' if names else 'it'} and run, or choose another "
                          f"folder (-o)")
    return files


# what the bundle and the printout read from a summary.json, and its JSON types
SUMMARY_TYPES = {"scene": (str,), "N": (int,), "t": (int, float), "steps": (int,), "compute_seconds": (int, float),
                 "outer_radius": (int, float), "energy": (dict,), "steps_this_run": (int,), "lambda": (int, float),
                 "density_rms_error": (int, float), "density_max_error": (int, float),
                 "density_error_radius": (int, float), "central_density": (int, float),
                 "source_digest": (str,), "code_version": (str,), "affine_max_eigenvalue_error": (int, float),
                 "affine_max_axis_angle_degrees": (int, float), "affine_rotation_error": (int, float)}
OPTIONAL_SUMMARY = {"steps_this_run", "lambda", "density_rms_error", "density_max_error", "density_error_radius",
                    "central_density", "source_digest", "code_version", "affine_max_eigenvalue_error",
                    "affine_max_axis_angle_degrees", "affine_rotation_error"}
