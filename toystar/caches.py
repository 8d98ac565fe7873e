"""The folders toystar keeps compiled code in, private to the user: numba's cache of
the kernels (chosen at import: numba reads NUMBA_CACHE_DIR once) and the generated
pair passes (toystar/compile/pair_passes.py).

Both hold what a run executes: a generated pass is imported, numba's index and data
files are pickles it loads. So a folder is used only where no other user can have put
anything in it (private_folder): the folder itself and each one toystar makes below it
is a folder, not a link, the user's own and writable by nobody else, checked with
lstat, never through a link; the folders above it (which toystar did not make) can be
renamed by nobody else (the user's or root's, and writable by others only if sticky,
as /tmp is). A folder that fails is never read: toystar takes the next place, and last
a fresh private folder (mkdtemp), removed at exit, where nothing can have been
planted. A folder the user named (NUMBA_CACHE_DIR, TOYSTAR_CACHE_DIR) that fails is
refused in one line by the command line and the API (toystar/environment.py).

numba's cache files cut short (a full disk, a killed write) are a cache miss: numba
compiles again and writes them anew, said in one line (guard_numba_cache), where numba
itself raises UnpicklingError on every run until they are deleted by hand.
"""

import atexit
import os
import shutil
import stat
import sys
import tempfile

_OTHERS_WRITE = stat.S_IWGRP | stat.S_IWOTH


class NotPrivate(Exception):
    """A folder another user may have written to: its path and why, as one line."""


def _euid():
    return os.geteuid() if hasattr(os, "geteuid") else None


def why_not_private(folder):
    """None where `folder` is private (a folder, not a link, the user's, writable by no
    one else: lstat, never through a link); else why not, in a few words."""
    try:
        st = os.lstat(folder)
    except OSError as exc:
        return exc.strerror or str(exc)
    if stat.S_ISLNK(st.st_mode):
        return "is a symbolic link"
    if not stat.S_ISDIR(st.st_mode):
        return "is not a folder"
    if _euid() is not None and st.st_uid != _euid():
        return f"belongs to another user (uid {st.st_uid})"
    if st.st_mode & _OTHERS_WRITE:
        return f"others may write to it (mode {stat.S_IMODE(st.st_mode):o})"
    return None


def _ancestors(folder):
    """`folder` and every folder above it, as written and with the links resolved."""
    seen = []
    for path in (os.path.abspath(folder), os.path.realpath(folder)):
        while path not in seen:
            seen.append(path)
            path = os.path.dirname(path)
    return seen


def why_replaceable(folder):
    """None where no other user can rename `folder` or a folder above it and put their
    own in its place; else which one and why."""
    for path in _ancestors(folder):
        try:
            st = os.lstat(path)
        except FileNotFoundError:
            continue  # (made by toystar, 0700, when it gets there)
        except OSError as exc:
            return f"{path}: {exc.strerror}"
        if stat.S_ISLNK(st.st_mode):
            continue  # the folder it leads to is in the list, and the link sits in one that is
        if _euid() is not None and st.st_uid not in (_euid(), 0):
            return f"{path} belongs to another user (uid {st.st_uid})"
        if st.st_mode & _OTHERS_WRITE and not st.st_mode & stat.S_ISVTX:
            return f"others may write to {path} (mode {stat.S_IMODE(st.st_mode):o})"
    return None


def check_given(folder):
    """Why a folder the user named may not hold code (None: it may), without making it."""
    why = why_replaceable(folder)
    if why is None and os.path.lexists(folder):
        why = why_not_private(folder)
        why = why and f"{folder} {why}"
    return why


def private_folder(above, *names, inside=None):
    """above/names[0]/names[1]/..., each of `names` made where missing (mode 0700): the
    path, when each of them is private (and the folder `inside` it, where there is
    one: Python's and numba's __pycache__), nobody else can replace `above` and a file
    can be made in it (tried, not asked: os.access says yes to root on a read-only
    mount). NotPrivate where a folder fails the rule, OSError where it cannot be made
    or written."""
    path = os.path.abspath(above)
    why = why_replaceable(path)
    if why:
        raise NotPrivate(why)
    os.makedirs(path, mode=0o700, exist_ok=True)
    for name in names:
        path = os.path.join(path, name)
        try:
            os.mkdir(path, 0o700)
        except FileExistsError:
            pass
        why = why_not_private(path)
        if why:
            raise NotPrivate(f"{path} {why}")
    if inside and os.path.lexists(os.path.join(path, inside)):
        why = why_not_private(os.path.join(path, inside))
        if why:
            raise NotPrivate(f"{os.path.join(path, inside)} {why}")
    fd, probe = tempfile.mkstemp(dir=path, prefix=".toystar-probe")
    os.close(fd)
    os.unlink(probe)
    return path


def fresh_private_folder(prefix):
    """A new folder only the user can use (mkdtemp: mode 0700, a name nobody could
    guess to plant first), removed when the process exits; None where none can be made."""
    try:
        path = tempfile.mkdtemp(prefix=prefix)
    except OSError:
        return None
    atexit.register(shutil.rmtree, path, ignore_errors=True)
    if why_replaceable(path):
        return None
    return path


def user_cache():
    """$XDG_CACHE_HOME, else ~/.cache (a relative XDG_CACHE_HOME is ignored, as the XDG
    base-directory specification says)."""
    given = os.environ.get("XDG_CACHE_HOME", "")
    return given if os.path.isabs(given) else os.path.join(os.path.expanduser("~"), ".cache")


def _uid():
    return os.getuid() if hasattr(os, "getuid") else 0


def given_place(folder):
    """A folder the user named, as (above, names) for private_folder."""
    folder = os.path.abspath(folder)
    return os.path.dirname(folder), (os.path.basename(folder),)


def cache_places(given, *names):
    """The places for a cache, in order, as (above, names) for private_folder: `names`
    in the folder the user `given` (None: none), in the user's cache, in the temporary
    folder."""
    above, root = given_place(given) if given else (None, None)
    return ([(above, root + names)] if given else []) + [(user_cache(), ("toystar",) + names),
                                                          (tempfile.gettempdir(), (f"toystar-{_uid()}",) + names)]


def first_private(places, prefix, inside=None):
    """The first of `places` that private_folder accepts, else a fresh private folder
    (then a second value says why the others were not used); None, why, where neither."""
    reasons = []
    for above, names in places:
        try:
            return private_folder(above, *names, inside=inside), None
        except (NotPrivate, OSError) as exc:
            reasons.append(str(exc))
    return fresh_private_folder(prefix), "; ".join(reasons)


# -- numba's cache ------------------------------------------------------------------------

GIVEN_NUMBA_CACHE_DIR = os.environ.get("NUMBA_CACHE_DIR") or None  # as the user set it


def _in_tree_private(package):
    """Whether numba's own place, the __pycache__ folders beside the package's sources,
    can be used: the package's made (or makeable) and private, as each one there is."""
    try:
        private_folder(package, "__pycache__")
    except (NotPrivate, OSError):
        return False
    return all(why_not_private(os.path.join(root, "__pycache__")) is None
               for root, dirs, _ in os.walk(package) if "__pycache__" in dirs)


def choose_numba_cache(package):
    """Where numba caches the compiled kernels, set before numba starts (it reads
    NUMBA_CACHE_DIR once): the user's NUMBA_CACHE_DIR where private, else numba's own
    place beside the package's sources (with no NUMBA_CACHE_DIR), else the user's cache,
    the temporary folder, a fresh private folder (one line says so: every run compiles),
    else caching off with one line: without a writable place numba's cache=True is a
    RuntimeError at import (a read-only install whose home is read-only too)."""
    given = GIVEN_NUMBA_CACHE_DIR
    if not given and _in_tree_private(package):
        return
    places = ([given_place(given)] if given else []) + cache_places(None, "numba")
    folder, why = first_private(places, "toystar-numba-")
    if folder and folder != os.environ.get("NUMBA_CACHE_DIR"):
        os.environ["NUMBA_CACHE_DIR"] = folder
    if folder and why:
        print(f"toystar: warning: no private folder for numba's cache of compiled code ({why}): a fresh one "
              f"for this run, which compiles its kernels", file=sys.stderr)
    if folder:
        return
    os.environ.pop("NUMBA_CACHE_DIR", None)  # (never a folder that failed)
    after_import("numba.core.dispatcher", _caching_off)
    print("toystar: warning: no writable folder for numba's cache of compiled code (the package, "
          "NUMBA_CACHE_DIR, ~/.cache, the temporary folder): caching off, every run compiles its kernels",
          file=sys.stderr)


# -- numba's cache files cut short --------------------------------------------------------

_warned = set()


def _cut_short(path, exc):
    folder = os.path.dirname(path)
    if folder not in _warned:
        _warned.add(folder)
        print(f"toystar: warning: numba's cache in {folder} is cut short or damaged ({os.path.basename(path)}: "
              f"{type(exc).__name__}): compiling its kernels again, which writes it anew", file=sys.stderr)


def _guard_cache_files(caching):
    """A cache index or data file that cannot be unpickled is a cache miss: numba then
    compiles and its save writes both files anew (the index from nothing)."""
    cls = caching.IndexDataCacheFile
    load_index, load_data = cls._load_index, cls._load_data

    def _load_index(self):
        try:
            return load_index(self)
        except OSError:
            raise
        except Exception as exc:  # noqa: BLE001 - a cut pickle fails in many ways (EOF, Unpickling, Value...)
            _cut_short(self._index_path, exc)
            return {}

    def _load_data(self, name):
        try:
            return load_data(self, name)
        except OSError:
            raise
        except Exception as exc:  # noqa: BLE001
            _cut_short(self._data_path(name), exc)
            return None  # (load() returns it: a miss)

    cls._load_index, cls._load_data = _load_index, _load_data


class _AfterImport:
    """On sys.meta_path: runs `then(module)` right after the module `name` first runs,
    so that toystar's guard is on numba before its first cache load without importing
    numba in ``import toystar`` (0.4 s)."""

    def __init__(self, name, then):
        self.name, self.then = name, then

    def find_spec(self, name, path, target=None):
        if name != self.name:
            return None
        sys.meta_path.remove(self)
        for finder in sys.meta_path:
            spec = finder.find_spec(name, path, target) if hasattr(finder, "find_spec") else None
            if spec is not None:
                break
        else:
            return None
        exec_module, then = spec.loader.exec_module, self.then

        def exec_then(module):
            exec_module(module)
            then(module)
        spec.loader.exec_module = exec_then
        return spec


def after_import(name, then):
    """then(module) once the module `name` is imported: now if it is already."""
    if name in sys.modules:
        then(sys.modules[name])
    else:
        sys.meta_path.insert(0, _AfterImport(name, then))


def _caching_off(dispatcher):
    dispatcher.Dispatcher.enable_caching = lambda self: None


def guard_numba_cache():
    """Cut cache files a miss (_guard_cache_files), from numba's first import on."""
    after_import("numba.core.caching", _guard_cache_files)
