"""Phantom built for the toy star, for the Phantom peer row (phantom_peer.py): a
scratch copy of the Phantom source tree the user names, toystar's own changes
applied to the copy (never to the user's tree), built with gfortran and OpenMP, and
cached by the tree's digest and the changes' digest.

The changes (each a text edit that must match exactly once, or the build stops
saying which file no longer matches):

- ``iexternalforce = 6`` (the toy star force) is -x, and only for r^2 <= 0.25: it
  becomes the sheet's -lambda x everywhere, with phi = lambda r^2 / 2 for the energy,
  lambda read from the environment variable TOYSTAR_LAMBDA when the force starts;
- with the global step, time + dt falls short of the print time by round-off, and the
  step that follows is ~1e-16 long (239 of them to t = 20): time is snapped to the
  print time when it is within 1e-10 dt of it;
- the setup ``toystar_peer`` (phantom_peer/setup_toystar_peer.f90, P = K rho^gamma,
  no thermal energy equation) and its reader of the dumps
  (phantom_peer/analysis_toystar_peer.f90), both toystar's own code, are added.

Phantom is GPL-3.0 with a condition of its own (section 7c of its LICENSE): it stays
a separate tree, read from the path given; nothing of it is kept in toystar.

The cache folder (``--phantom-cache``, default ``$XDG_CACHE_HOME/toystar-phantom``
or ``~/.cache/toystar-phantom``) must be the user's own and private (mode 0700,
checked without following links): the binaries in it are run.
"""

import hashlib
import os
import shutil
import stat
import subprocess
import tempfile
from pathlib import Path

HERE = Path(__file__).resolve().parent / "phantom_peer"
SETUP, SETUP_FILE, ANALYSIS_FILE = "toystar_peer", "setup_toystar_peer.f90", "analysis_toystar_peer.f90"
MAKE = ["make", f"SETUP={SETUP}", "SYSTEM=gfortran", "OPENMP=yes"]  # not -j: Phantom's module order

TOY_FORCE_OLD = """    r2 = xi**2 + yi**2 + zi**2
    if (r2 <= 0.25) then
       fextxi = -xi
       fextyi = -yi
       fextzi = -zi
       phi    = 0.5*r2
    endif
"""
TOY_FORCE_NEW = """    r2 = xi**2 + yi**2 + zi**2
    fextxi = -toystar_lambda*xi
    fextyi = -toystar_lambda*yi
    fextzi = -toystar_lambda*zi
    phi    = 0.5*toystar_lambda*r2
"""
LAMBDA_INIT = """ case(iext_toystar)
    call get_environment_variable('TOYSTAR_LAMBDA',lambda_value,status=lambda_status)
    if (lambda_status == 0) read(lambda_value,*,iostat=lambda_status) toystar_lambda
    if (lambda_status /= 0) then
       call error('externalforces','the toy star force needs TOYSTAR_LAMBDA, a number')
       ierr = ierr + 1
    endif
"""
INIT_DECL = """ integer, intent(out) :: ierr

 ierr = 0
 select case(iexternalforce)
"""
SNAP_OLD = """    if (id==master) time = time + dt
"""
SNAP_NEW = """    if (id==master) time = time + dt
    if (abs(time - tprint) < 1.e-10*dt) time = tprint
"""
SETUP_BLOCK = f"""
ifeq ($(SETUP), {SETUP})
#   toystar's peer row: the toy star from toystar's particle file
    SETUPFILE= {SETUP_FILE}
    ANALYSIS= {ANALYSIS_FILE}
    ISOTHERMAL=yes
    KNOWN_SETUP=yes
endif
"""

# (file in the tree, old text, new text): old must occur exactly once
EDITS = (
    ("src/main/externalforces.f90", " real, public :: charge\n",
     " real, public :: charge\n real, public :: toystar_lambda = 1.  ! toystar's peer row: from TOYSTAR_LAMBDA\n"),
    ("src/main/externalforces.f90", TOY_FORCE_OLD, TOY_FORCE_NEW),
    ("src/main/externalforces.f90", INIT_DECL,
     INIT_DECL.replace(" integer, intent(out) :: ierr\n", " integer, intent(out) :: ierr\n"
                       " character(len=64) :: lambda_value\n integer :: lambda_status\n") + LAMBDA_INIT),
    ("src/main/evolve_utils.F90", SNAP_OLD, SNAP_NEW),
)


class BuildError(Exception):
    """The copy, an edit or the build failed: the message says which and why."""


def changes_digest():
    """The digest of toystar's changes: the edits and the two Fortran files."""
    h = hashlib.sha256()
    for path, old, new in EDITS:
        h.update(f"{path}\0{old}\0{new}\0".encode())
    h.update(SETUP_BLOCK.encode())
    for name in (SETUP_FILE, ANALYSIS_FILE):
        h.update((HERE / name).read_bytes())
    h.update(" ".join(MAKE).encode())
    return h.hexdigest()


def _skipped(rel):
    # build products in a tree someone has built in: not the source
    return rel.parts[:1] == ("bin",) or rel.suffix in (".o", ".mod", ".a", ".so")


def tree_digest(src):
    """The digest of a Phantom tree's files (paths and contents, links as links,
    build products left out)."""
    src = Path(src)
    h = hashlib.sha256()
    for root, dirs, files in os.walk(src):  # os.walk does not follow links to folders
        dirs.sort()
        for name in sorted(files):
            path = Path(root) / name
            rel = path.relative_to(src)
            if _skipped(rel):
                continue
            h.update(str(rel).encode() + b"\0")
            h.update(os.readlink(path).encode() if path.is_symlink() else path.read_bytes())
            h.update(b"\0")
    return h.hexdigest()


def check_phantom_tree(src):
    """None when `src` looks like a Phantom source tree, else why not."""
    src = Path(src)
    for rel in ("build/Makefile", "build/Makefile_setups", "src/main/externalforces.f90", "src/main/evolve_utils.F90"):
        if not (src / rel).is_file():
            return f"{src} is not a Phantom source tree (no {rel})"
    return None


def private_folder(path):
    """Create `path` (mode 0700) or check that it is a folder of this user's that no
    one else can write or read, without following a link; return it."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    try:
        os.mkdir(path, 0o700)
    except FileExistsError:
        pass
    st = os.lstat(path)
    if not stat.S_ISDIR(st.st_mode):
        raise BuildError(f"{path}: the Phantom build cache is not a folder (a link or a file): remove it or "
                         "give --phantom-cache another")
    if st.st_uid != os.getuid() or st.st_mode & 0o077:
        raise BuildError(f"{path}: the Phantom build cache must be yours and private (mode 0700, is "
                         f"{stat.S_IMODE(st.st_mode):04o}, owner uid {st.st_uid}): its binaries are run")
    return path


def default_cache():
    base = os.environ.get("XDG_CACHE_HOME") or str(Path.home() / ".cache")
    return Path(base) / "toystar-phantom"


def apply_changes(tree):
    """toystar's edits and files into the scratch copy `tree`."""
    tree = Path(tree)
    for rel, old, new in EDITS:
        path = tree / rel
        text = path.read_text()
        if text.count(old) != 1:
            raise BuildError(f"{path}: toystar's change does not apply (its text occurs {text.count(old)} times, "
                             "not once): this Phantom is not the one the row was written for")
        path.write_text(text.replace(old, new))
    with open(tree / "build" / "Makefile_setups", "a") as f:
        f.write(SETUP_BLOCK)
    shutil.copy(HERE / SETUP_FILE, tree / "src" / "setup" / SETUP_FILE)
    shutil.copy(HERE / ANALYSIS_FILE, tree / "src" / "utils" / ANALYSIS_FILE)


def scratch_copy(src, tree):
    """A copy of the tree `src` at `tree` without its build products, writable (a
    read-only tree, an unpacked archive or a shared copy, copies read-only), with an
    empty bin/; returns `tree`."""
    src, tree = Path(src), Path(tree)
    shutil.copytree(src, tree, symlinks=True, ignore=lambda d, names: [
        n for n in names if _skipped((Path(d) / n).relative_to(src))])
    _make_writable(tree)
    (tree / "bin").mkdir(exist_ok=True)
    return tree


def _make_writable(tree):
    for root, dirs, files in os.walk(tree):
        for name in [*dirs, *files]:
            path = os.path.join(root, name)
            mode = os.lstat(path).st_mode
            if not stat.S_ISLNK(mode):
                os.chmod(path, stat.S_IMODE(mode) | stat.S_IWUSR)
    os.chmod(tree, stat.S_IMODE(os.lstat(tree).st_mode) | stat.S_IWUSR)


def build(src, cache=None, say=print):
    """The folder of phantom, phantomsetup and phantomanalysis built from the tree
    `src` with toystar's changes: from the cache, or built into it (a few minutes)."""
    why = check_phantom_tree(src)
    if why:
        raise BuildError(why)
    cache = private_folder(cache or default_cache())
    key = f"{tree_digest(src)[:16]}-{changes_digest()[:16]}"
    done = cache / key
    if (done / "phantom").is_file():
        return private_folder(done)
    say(f"building Phantom from {src} with toystar's changes (a few minutes; cached in {done}) ...")
    scratch = Path(tempfile.mkdtemp(prefix="build-", dir=cache))  # mode 0700
    try:
        tree = scratch_copy(src, scratch / "phantom")
        apply_changes(tree)
        for target in ([], ["setup"], ["analysis"]):
            out = subprocess.run(MAKE + target, cwd=tree, capture_output=True, text=True)
            if out.returncode != 0:
                raise BuildError(f"make {' '.join(MAKE[1:] + target)} failed in {tree}:\n"
                                 f"{(out.stdout + out.stderr)[-3000:]}")
        result = scratch / "bin"
        result.mkdir(mode=0o700)
        for name in ("phantom", "phantomsetup", "phantomanalysis"):
            shutil.copy2(tree / "bin" / name, result / name)
        os.replace(result, done)  # whole, or not at all
    finally:
        shutil.rmtree(scratch, ignore_errors=True)
    return private_folder(done)
