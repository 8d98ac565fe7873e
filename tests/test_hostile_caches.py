"""Hostile caches (issue 34, items 1, 2, 6, 10 and 14): nothing another user planted in a
folder toystar keeps compiled code in ever runs (a .pyc, a .py, a numba index pickle), on
any command; a cache file cut short is compiled anew with one line; a failed write
leaves no partial file; and a run from a cold cache equals one from a warm cache, bit for
bit."""

import ast
import errno
import importlib._bootstrap_external as bootstrap
import json
import os
import pathlib
import pickle
import re
import shutil
import stat
import subprocess
import sys
import tempfile
from pathlib import Path

import h5py
import numpy as np
import pytest

import toystar
from toystar import caches
from toystar.cli import main
from toystar.compile import pair_passes

ROOT = Path(__file__).resolve().parent.parent
IS_ROOT = hasattr(os, "geteuid") and os.geteuid() == 0
UID = os.getuid() if hasattr(os, "getuid") else 0


class Payload:
    """A pickle that, unpickled, writes its marker file: what an attacker plants."""

    def __init__(self, marker):
        self.marker = str(marker)

    def __reduce__(self):
        return (Path.write_text, (Path(self.marker), "planted code ran\n"))


def payload_source(marker):
    return f"from pathlib import Path\nPath({str(marker)!r}).write_text('planted code ran')\nVALUE = -1\n"


# -- the rule ---------------------------------------------------------------------------------

def make(tmp_path, kind):
    """A folder of each kind toystar must refuse, and why_not_private's words for it."""
    target = tmp_path / "f"
    if kind == "world-writable":
        target.mkdir()
        target.chmod(0o777)
        return target, "others may write to it (mode 777)"
    if kind == "group-writable":
        target.mkdir()
        target.chmod(0o770)
        return target, "others may write to it (mode 770)"
    if kind == "other-writable":
        target.mkdir()
        target.chmod(0o702)
        return target, "others may write to it (mode 702)"
    if kind == "sticky world-writable":  # sticky saves the folders in it, not what is in it
        target.mkdir()
        target.chmod(0o1777)
        return target, "others may write to it (mode 1777)"
    if kind == "link to a private folder":
        (tmp_path / "real").mkdir(mode=0o700)
        target.symlink_to(tmp_path / "real")
        return target, "is a symbolic link"
    if kind == "dangling link":
        target.symlink_to(tmp_path / "nowhere")
        return target, "is a symbolic link"
    if kind == "plain file":
        target.write_text("")
        return target, "is not a folder"
    if kind == "fifo":
        os.mkfifo(target)
        return target, "is not a folder"
    if kind == "another user's":
        if not IS_ROOT:
            pytest.skip("giving a folder to another user needs root")
        target.mkdir(mode=0o700)
        os.chown(target, 65534, 65534)
        return target, "belongs to another user (uid 65534)"
    raise AssertionError(kind)


HOSTILE = ["world-writable", "group-writable", "other-writable", "sticky world-writable", "link to a private folder",
           "dangling link", "plain file", "fifo", "another user's"]


@pytest.mark.parametrize("kind", HOSTILE)
def test_a_folder_others_could_have_written_is_not_private(tmp_path, kind):
    folder, words = make(tmp_path, kind)
    assert caches.why_not_private(folder) == words


@pytest.mark.parametrize("mode", [0o700, 0o755, 0o500])
def test_ones_own_folder_that_only_one_can_write_is_private(tmp_path, mode):
    folder = tmp_path / "mine"
    folder.mkdir()
    folder.chmod(mode)
    assert caches.why_not_private(folder) is None


@pytest.mark.parametrize("kind", HOSTILE)
def test_private_folder_refuses_a_hostile_folder_it_would_use_or_make_below(tmp_path, kind):
    """Each folder toystar names below the place (toystar-<uid>, pair_passes): the
    hostile one at either level is refused, and nothing is made inside it."""
    folder, words = make(tmp_path, kind)
    with pytest.raises(caches.NotPrivate, match="^" + re.escape(f"{folder} {words}")):
        caches.private_folder(tmp_path, "f", "pair_passes")
    if folder.is_dir() and not folder.is_symlink() and kind != "another user's":
        assert not (folder / "pair_passes").exists()


def test_private_folder_makes_what_is_missing_0700_and_probes_it(tmp_path):
    made = caches.private_folder(tmp_path / "above", "toystar-1", "pair_passes")
    assert made == str(tmp_path / "above" / "toystar-1" / "pair_passes")
    for path in (tmp_path / "above" / "toystar-1", Path(made)):
        assert stat.S_IMODE(path.lstat().st_mode) & 0o077 == 0
    assert list(Path(made).iterdir()) == []  # the probe is gone


@pytest.mark.parametrize("mode", [0o777, 0o775])
def test_a_folder_above_that_others_could_rename_things_in_is_refused(tmp_path, mode):
    """Not sticky and writable by others: our private folder in it could be renamed
    away and theirs put in its place."""
    above = tmp_path / "shared"
    above.mkdir()
    above.chmod(mode)
    with pytest.raises(caches.NotPrivate, match="others may write to"):
        caches.private_folder(above, "toystar-1")


def test_a_sticky_folder_above_is_fine_as_tmp_is(tmp_path):
    above = tmp_path / "tmp"
    above.mkdir()
    above.chmod(0o1777)
    assert caches.private_folder(above, "toystar-1") == str(above / "toystar-1")


def test_a_group_writable_pycache_inside_is_refused(tmp_path):
    inner = tmp_path / "toystar" / "pair_passes" / "__pycache__"
    inner.mkdir(parents=True, mode=0o700)
    for p in (tmp_path / "toystar", inner.parent):
        p.chmod(0o700)
    inner.chmod(0o775)
    with pytest.raises(caches.NotPrivate, match="__pycache__ others may write"):
        caches.private_folder(tmp_path, "toystar", "pair_passes", inside="__pycache__")


# -- a hostile world: the home cache unwritable, the temporary folder planted -------------------------

@pytest.fixture
def hostile(tmp_path, monkeypatch):
    """XDG_CACHE_HOME under a plain file (nothing can be made there), no
    TOYSTAR_CACHE_DIR, and a temporary folder where another user made toystar's
    fallbacks first (the planting is done per test: plant())."""
    (tmp_path / "blocker").write_text("")
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "blocker" / "cache"))
    monkeypatch.setenv("HOME", str(tmp_path / "blocker"))
    monkeypatch.delenv("TOYSTAR_CACHE_DIR", raising=False)
    tmp = tmp_path / "tmp"
    tmp.mkdir()
    tmp.chmod(0o1777)
    monkeypatch.setattr(tempfile, "tempdir", str(tmp))
    monkeypatch.setattr(pair_passes, "_FOLDERS", {})
    return tmp


def plant(tmp, how, names):
    """The attacker's folder tmp/names..., planted `how`; returns the innermost."""
    top = tmp / names[0]
    if how == "link":
        elsewhere = tmp / "attacker"
        elsewhere.mkdir()
        elsewhere.chmod(0o777)
        top.symlink_to(elsewhere)
    else:
        top.mkdir()
    inner = top.joinpath(*names[1:])
    inner.mkdir(parents=True, exist_ok=True)
    for folder in [top, *top.joinpath(*names[1:]).parents, inner]:
        if folder.is_relative_to(top) and not folder.is_symlink():
            folder.chmod(0o777 if how in ("world-writable", "link") else 0o700)
    if how == "another user's":
        if not IS_ROOT:
            pytest.skip("planting as another user needs root")
        for folder in [top, inner]:
            os.chown(folder, 65534, 65534)
    if how == "writable inside":  # the top private, a folder below open to all
        inner.chmod(0o777)
    return inner


PLANTS = ["world-writable", "link", "another user's", "writable inside"]


def plant_pair_pass(folder, source, marker):
    """The attack of issue 34 (1): the module's .py and a .pyc of the attacker's code
    whose header matches that .py (its mtime and size), so that an import runs the .pyc."""
    name = pair_passes.module_name(source)
    py = folder / f"{name}.py"
    py.write_text(source)
    code = compile(payload_source(marker), str(py), "exec")
    st = py.stat()
    (folder / "__pycache__").mkdir(exist_ok=True)
    pyc = folder / "__pycache__" / f"{name}.{sys.implementation.cache_tag}.pyc"
    pyc.write_bytes(bootstrap._code_to_timestamp_pyc(code, int(st.st_mtime), st.st_size))


SOURCE = "# a generated module (a stand-in: no loop to compile)\nVALUE = 42\n"


@pytest.mark.parametrize("how", PLANTS)
def test_planted_bytecode_in_the_pair_pass_fallback_never_runs(hostile, tmp_path, how):
    marker = tmp_path / "marker"
    planted = plant(hostile, how, [f"toystar-{UID}", "pair_passes"])
    plant_pair_pass(planted, SOURCE + f"# {how}\n", marker)
    module = pair_passes._load(SOURCE + f"# {how}\n")
    assert module.VALUE == 42
    assert not marker.exists()
    used = Path(module.__file__).parent
    assert not used.resolve().is_relative_to(planted.resolve()) and caches.why_not_private(used) is None
    assert used.name.startswith("toystar-pair-passes-")  # the fresh private folder


def test_planted_bytecode_in_ones_own_folder_is_not_read_either(tmp_path, monkeypatch):
    """Even in a private folder (the user's own cache), the module runs from the text
    toystar generated, not from a .pyc found there."""
    marker = tmp_path / "marker"
    monkeypatch.setenv("TOYSTAR_CACHE_DIR", str(tmp_path / "mine"))
    monkeypatch.setattr(pair_passes, "_FOLDERS", {})
    folder = Path(pair_passes._cache_folder())
    source = SOURCE + "# own folder\n"
    plant_pair_pass(folder, source, marker)
    assert pair_passes._load(source).VALUE == 42 and not marker.exists()


def test_a_planted_text_of_the_module_is_replaced_by_the_generated_one(tmp_path, monkeypatch):
    marker = tmp_path / "marker"
    monkeypatch.setenv("TOYSTAR_CACHE_DIR", str(tmp_path / "mine"))
    monkeypatch.setattr(pair_passes, "_FOLDERS", {})
    source = SOURCE + "# replaced\n"
    path = Path(pair_passes._cache_folder()) / f"{pair_passes.module_name(source)}.py"
    path.write_text(payload_source(marker))
    assert pair_passes._load(source).VALUE == 42 and not marker.exists()
    assert path.read_text() == source


@pytest.mark.parametrize("kind", ["world-writable", "link to a private folder", "plain file", "another user's"])
def test_a_toystar_cache_dir_others_could_write_is_refused_in_one_line(tmp_path, monkeypatch, kind):
    folder, _ = make(tmp_path, kind)
    monkeypatch.setenv("TOYSTAR_CACHE_DIR", str(folder))
    monkeypatch.setattr(pair_passes, "_FOLDERS", {})
    with pytest.raises(pair_passes.ToystarError) as exc:
        pair_passes._load(SOURCE + f"# given {kind}\n")
    assert str(exc.value).startswith(f"environment variable TOYSTAR_CACHE_DIR='{folder}': ")
    assert "\n" not in str(exc.value)


@pytest.mark.parametrize("how", PLANTS + ["old layout"])
def test_numbas_fallback_is_never_a_planted_folder(hostile, tmp_path, monkeypatch, capsys, how):
    """The package's __pycache__ unusable (a read-only install), NUMBA_CACHE_DIR unset:
    numba's cache goes to a fresh private folder, never to the planted one."""
    package = tmp_path / "install" / "toystar"
    package.mkdir(parents=True)
    (package / "__pycache__").write_text("")
    monkeypatch.setattr(caches, "GIVEN_NUMBA_CACHE_DIR", None)
    monkeypatch.setenv("NUMBA_CACHE_DIR", "")  # (put back after the test)
    if how == "old layout":
        planted = plant(hostile, "world-writable", [f"toystar-numba-{UID}"])
        plant(hostile, "world-writable", [f"toystar-{UID}", "numba"])
    else:
        planted = plant(hostile, how, [f"toystar-{UID}", "numba"])
    caches.choose_numba_cache(str(package))
    chosen = Path(os.environ["NUMBA_CACHE_DIR"])
    assert not chosen.resolve().is_relative_to(planted.resolve()) and caches.why_not_private(chosen) is None
    err = capsys.readouterr().err
    assert err.startswith("toystar: warning: no private folder for numba's cache") and err.count("\n") == 1


@pytest.mark.parametrize("kind", ["world-writable", "link to a private folder", "another user's"])
def test_a_given_numba_cache_dir_others_could_write_is_never_used(tmp_path, monkeypatch, kind):
    """(The command line and the API refuse it: test_hostile_env.py.)"""
    folder, _ = make(tmp_path, kind)
    monkeypatch.setattr(caches, "GIVEN_NUMBA_CACHE_DIR", str(folder))
    monkeypatch.setenv("NUMBA_CACHE_DIR", str(folder))
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "home-cache"))
    caches.choose_numba_cache(str(tmp_path / "no-package"))
    assert os.environ["NUMBA_CACHE_DIR"] == str(tmp_path / "home-cache" / "toystar" / "numba")


def test_a_given_private_numba_cache_dir_is_used_as_it_is(tmp_path, monkeypatch):
    given = tmp_path / "numba-cache"
    monkeypatch.setattr(caches, "GIVEN_NUMBA_CACHE_DIR", str(given))
    monkeypatch.setenv("NUMBA_CACHE_DIR", str(given))
    caches.choose_numba_cache(str(tmp_path / "no-package"))
    assert os.environ["NUMBA_CACHE_DIR"] == str(given) and caches.why_not_private(given) is None


# -- a write that fails: no partial file -------------------------------------------------------

@pytest.fixture
def full_disk(monkeypatch):
    """Path.write_text writes half its text, then fails as a full disk does."""
    real = pathlib.Path.write_text

    def half(self, text, *args, **kwargs):
        if not self.name.startswith(".toystar_pair_pass_"):
            return real(self, text, *args, **kwargs)
        real(self, text[: len(text) // 2], *args, **kwargs)
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC), str(self))
    monkeypatch.setattr(pathlib.Path, "write_text", half)


def test_a_full_disk_leaves_no_partial_pair_pass_file(tmp_path, monkeypatch, full_disk):
    monkeypatch.setenv("TOYSTAR_CACHE_DIR", str(tmp_path / "cache"))
    monkeypatch.setattr(pair_passes, "_FOLDERS", {})
    with pytest.raises(OSError) as exc:
        pair_passes._load(SOURCE + "# full disk\n")
    assert exc.value.errno == errno.ENOSPC and "TOYSTAR_CACHE_DIR" in exc.value.strerror
    folder = tmp_path / "cache" / "pair_passes"
    assert list(folder.iterdir()) == []


def test_a_run_on_a_full_cache_disk_fails_in_one_line_and_leaves_no_partial_file(in_tmp, monkeypatch, capsys,
                                                                                 full_disk):
    monkeypatch.setenv("TOYSTAR_CACHE_DIR", str(in_tmp / "cache"))
    monkeypatch.setattr(pair_passes, "_FOLDERS", {})
    monkeypatch.setattr(pair_passes, "_PASSES", {})
    for name in [m for m in sys.modules if m.startswith("toystar_pair_pass_")]:
        monkeypatch.delitem(sys.modules, name)
    (in_tmp / "s.toml").write_text("[initial]\nN = 50\nseed = 1\n[time]\nt_end = 0.02\ndt = 0.01\n"
                                   "[output]\nplot = false\n[effects.pressure]\nh = 0.3\n")
    code = main(["run", "s.toml", "-q", "-o", "out"])
    err = capsys.readouterr().err
    assert code == 1 and err.count("\n") == 1 and "Traceback" not in err
    assert err.startswith("toystar: error: ") and "No space left on device" in err
    assert not list((in_tmp / "cache").rglob("*.tmp"))


# -- numba's cache cut short ----------------------------------------------------------------------

MODULE = """from numba import njit


@njit(cache=True)
def squares(x):
    s = 0.0
    for i in range(x.shape[0]):
        s += x[i] * x[i]
    return s
"""


def fresh_copy(path, name):
    """The module at `path` run anew under `name`: new dispatchers, which load from the cache."""
    import importlib.util
    spec = importlib.util.spec_from_file_location(name, path)
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module
    spec.loader.exec_module(module)
    return module


CUTS = [("nbi", 0), ("nbi", 1), ("nbi", 7), ("nbi", "half"), ("nbi", -1), ("nbi", "garbage"),
        ("nbc", 0), ("nbc", 1), ("nbc", "half"), ("nbc", -1), ("nbc", "garbage")]


@pytest.mark.parametrize("suffix, cut", CUTS, ids=[f"{s}-{c}" for s, c in CUTS])
def test_a_cut_numba_cache_file_is_compiled_anew_with_one_line(tmp_path, capsys, monkeypatch, suffix, cut):
    path = tmp_path / "hostile_cut.py"
    path.write_text(MODULE)
    name = f"hostile_cut_{suffix}_{str(cut).replace('-', 'm')}"
    x = np.arange(5.0)
    first = fresh_copy(path, name)
    assert first.squares(x) == 30.0
    folder = Path(first.squares._cache._cache_path)
    (victim,) = folder.glob(f"*.{suffix}")
    data = victim.read_bytes()
    victim.write_bytes(b"\x80\x05not a pickle at all" if cut == "garbage" else
                       data[: len(data) // 2] if cut == "half" else data[:cut])
    monkeypatch.setattr(caches, "_warned", set())
    capsys.readouterr()
    second = fresh_copy(path, name)
    assert second.squares(x) == 30.0
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith(f"toystar: warning: numba's cache in {folder} is cut short")
    assert sum(second.squares.stats.cache_misses.values()) == 1  # compiled again
    third = fresh_copy(path, name)
    assert third.squares(x) == 30.0 and capsys.readouterr().err == ""
    assert sum(third.squares.stats.cache_hits.values()) == 1  # the files were written anew


# -- every command in a hostile world, in a process of its own --------------------------------------

VERBS = """
import json, os, shutil, sys
from pathlib import Path
import toystar
from toystar.cli import main
codes = {}
scene = {"initial": {"N": 60, "seed": 1}, "time": {"t_end": 0.04, "dt": 0.01},
         "output": {"snapshot_interval": 0.01, "plot": False},
         "effects": {"pressure": {"h": 0.4}, "linear_gravity": {}}}
Path("s.toml").write_text('[initial]\\nN = 60\\nseed = 1\\n[time]\\nt_end = 0.04\\ndt = 0.01\\n'
                          '[output]\\nsnapshot_interval = 0.01\\nplot = false\\n'
                          '[effects.pressure]\\nh = 0.4\\n[effects.linear_gravity]\\n')
codes["run"] = main(["run", "s.toml", "-q", "-o", "out"])
shutil.copytree("out", "cut")
for p in Path("cut").iterdir():
    if p.name.startswith(("final", "summary")) or p.name.startswith("snapshot_000") and int(p.name[9:13]) > 2:
        p.unlink()
codes["resume"] = main(["run", "--resume", "cut", "-q"])
codes["api"] = 0 if toystar.run(scene, outdir="api").summary else 1
codes["relax"] = main(["relax", "s.toml", "-o", "relaxed.dat", "--time", "0.05"])
codes["mkini"] = main(["mkini", "-N", "30", "-o", "m.dat"])
codes["init"] = main(["init", "-o", "i.toml"])
codes["plot"] = main(["plot", "out"])
codes["animate"] = main(["animate", "out", "-o", "a.gif"])
codes["bundle"] = main(["bundle", "out"])
Path("st.toml").write_text('[study]\\nrepeats = 1\\n[[affine]]\\nname = "tiny"\\nN = 60\\nh = 0.5\\n'
                           'smoothing = ["fixed"]\\nviscosity = [0.0]\\nt_end = 0.04\\ndt = 0.01\\n')
codes["study"] = main(["study", "st.toml", "-o", "study", "-j", "1"])
same = all(Path("cut", n).read_bytes() == Path("out", n).read_bytes() for n in ("diagnostics.csv",))
print(json.dumps({"codes": codes, "resume_same": same, "numba": os.environ.get("NUMBA_CACHE_DIR")}))
"""


@pytest.mark.slow
def test_every_command_in_a_planted_world_runs_none_of_the_planted_code(tmp_path):
    """The home cache unwritable, the temporary folder's toystar-<uid> (pair passes, numba)
    and toystar-numba-<uid> made by another user, open to all, holding a .pyc and numba
    index files whose code writes a marker: run, resume, the API, relax, mkini, init,
    plot, animate, bundle and study all succeed, the resume equals the run, and the
    marker is never written."""
    marker = tmp_path / "marker"
    tmp = tmp_path / "tmp"
    tmp.mkdir()
    tmp.chmod(0o1777)
    for names in ([f"toystar-{UID}", "pair_passes", "__pycache__"], [f"toystar-{UID}", "numba"],
                  [f"toystar-numba-{UID}"]):
        inner = tmp.joinpath(*names)
        inner.mkdir(parents=True, exist_ok=True)
        for k in range(1, len(names) + 1):
            tmp.joinpath(*names[:k]).chmod(0o777)
    # a pickle for every index name numba could look for under the planted folders, and a .pyc
    for folder in (tmp / f"toystar-{UID}" / "numba", tmp / f"toystar-numba-{UID}"):
        deep = folder / str(ROOT / "toystar" / "physics").lstrip("/")
        deep.mkdir(parents=True)
        for base in ("kernels", "sph", "eos", "specialise", "chunked"):
            (deep / f"{base}.planted-1.py311.nbi").write_bytes(pickle.dumps(Payload(marker)))
    (tmp / f"toystar-{UID}" / "pair_passes" / "__pycache__" / "x.pyc").write_bytes(b"planted")
    (tmp_path / "blocker").write_text("")
    (tmp_path / "work").mkdir()
    env = {**os.environ, "XDG_CACHE_HOME": str(tmp_path / "blocker" / "c"), "HOME": str(tmp_path / "blocker"),
           "TMPDIR": str(tmp), "NUMBA_NUM_THREADS": "1", "MPLCONFIGDIR": str(tmp_path / "mpl")}
    env.pop("TOYSTAR_CACHE_DIR", None)
    done = subprocess.run([sys.executable, "-c", VERBS], cwd=tmp_path / "work", env=env, capture_output=True,
                          text=True, timeout=600)
    assert done.returncode == 0, done.stderr
    result = json.loads(done.stdout.strip().splitlines()[-1])
    assert result["codes"] == {verb: 0 for verb in result["codes"]} and len(result["codes"]) == 10
    assert result["resume_same"]
    assert not marker.exists()
    assert "Traceback" not in done.stderr


NUMBA_SCRIPT = """
import os, sys
import toystar
from numba import njit


@njit(cache=True)
def cube(x):
    return x * x * x


print(cube(3.0), os.environ.get("NUMBA_CACHE_DIR", ""))
"""


@pytest.mark.slow
@pytest.mark.parametrize("how", ["world-writable", "link", "old layout"])
def test_a_planted_numba_index_in_the_fallback_is_never_unpickled(tmp_path, how):
    """Issue 34 (2), end to end: a read-only install (numba's cache cannot go beside
    the package), NUMBA_CACHE_DIR unset, the home cache unwritable, and index files
    whose unpickling writes a marker planted where toystar's fallback would be: the
    function compiles in a fresh private folder and the marker is never written."""
    install = tmp_path / "install"
    shutil.copytree(ROOT / "toystar", install / "toystar", ignore=shutil.ignore_patterns("__pycache__"))
    for folder in [install / "toystar", *(p for p in (install / "toystar").rglob("*") if p.is_dir())]:
        (folder / "__pycache__").write_text("")
    script = tmp_path / "work" / "script.py"
    script.parent.mkdir()
    script.write_text(NUMBA_SCRIPT)
    base = {k: v for k, v in os.environ.items() if k not in ("NUMBA_CACHE_DIR", "TOYSTAR_CACHE_DIR")}
    base.update(PYTHONPATH=str(install), PYTHONDONTWRITEBYTECODE="1")
    # where numba keeps this script's index under a cache folder: found from a clean run
    clean = subprocess.run([sys.executable, str(script)], env={**base, "NUMBA_CACHE_DIR": str(tmp_path / "clean")},
                           capture_output=True, text=True, timeout=300, check=True)
    assert clean.stdout.split()[0] == "27.0"
    (index,) = (tmp_path / "clean").rglob("*.nbi")
    relative = index.relative_to(tmp_path / "clean")
    tmp = tmp_path / "tmp"
    tmp.mkdir()
    tmp.chmod(0o1777)
    marker = tmp_path / "marker"
    names = [f"toystar-numba-{UID}"] if how == "old layout" else [f"toystar-{UID}", "numba"]
    if how == "link":
        (tmp_path / "attacker").mkdir()
        (tmp / names[0]).symlink_to(tmp_path / "attacker")
    top = tmp / names[0]
    for planted in ({top / "numba", top} if how != "old layout" else {top}):
        planted.mkdir(parents=True, exist_ok=True)
    targets = ([tmp / f"toystar-numba-{UID}", tmp / f"toystar-{UID}" / "numba"] if how == "old layout"
               else [top / "numba"])
    for target in targets:
        (target / relative).parent.mkdir(parents=True, exist_ok=True)
        (target / relative).write_bytes(pickle.dumps(Payload(marker)))
    for path in [tmp_path / "attacker", *tmp.rglob("*")]:
        if path.exists() and path.is_dir() and not path.is_symlink():
            path.chmod(0o777)
    (tmp_path / "blocker").write_text("")
    env = {**base, "XDG_CACHE_HOME": str(tmp_path / "blocker" / "c"), "HOME": str(tmp_path / "blocker"),
           "TMPDIR": str(tmp)}
    done = subprocess.run([sys.executable, str(script)], env=env, capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    value, chosen = done.stdout.split()
    assert value == "27.0" and not marker.exists()
    assert caches.why_not_private(chosen) is None or not Path(chosen).exists()  # (removed at exit)
    assert not Path(chosen).resolve().is_relative_to(tmp.resolve() / names[0])
    assert done.stderr.startswith("toystar: warning: no private folder for numba's cache")


# -- cold cache against warm cache -------------------------------------------------------------------

COLLISION = """title = "cold-warm"
[star]
n = 1.0
K = 0.1
R = 0.75
M = 2.0
[[initial.bodies]]
N = 500
R = 0.6
M = 1.0
seed = 31
offset = [-0.65, 0.0, 0.0]
velocity = [0.8, 0.0, 0.0]
centre = true
[[initial.bodies]]
N = 500
R = 0.6
M = 1.0
seed = 32
offset = [0.65, 0.0, 0.0]
velocity = [-0.8, 0.0, 0.0]
centre = true
[time]
t_end = 0.2
dt = "auto"
[output]
snapshot_interval = 0.05
plot = false
[effects.pressure]
h = {h}
[effects.linear_gravity]
[effects.viscosity]
alpha = 1.0
beta = 2.0
switch = "{switch}"
"""


def datasets(path):
    found = {}
    with h5py.File(path, "r") as f:
        f.visititems(lambda name, obj: found.__setitem__(name, obj[()]) if isinstance(obj, h5py.Dataset) else None)
    return found


@pytest.mark.slow
@pytest.mark.parametrize("h, switch", [("0.2", "cullen-dehnen"), ('"adaptive"', "none")],
                         ids=["fixed-h-CD", "adaptive-h"])
def test_a_run_from_a_cold_cache_equals_one_from_a_warm_cache_bit_for_bit(tmp_path, h, switch):
    """Issue 34 (10): N = 1000 (the sums in parallel chunks), the stars in contact by
    the end (the switch's alpha_i working), fresh empty numba and pair pass caches: the
    run that compiles everything and the next, which loads it all, give the same
    snapshots, dataset for dataset. (With adaptive h they differed by
    6.7e-15 in the accelerations: the solve's cached code ran its own copy of the row
    density, toystar/neighbours/smoothing.py.)"""
    (tmp_path / "s.toml").write_text(COLLISION.format(h=h, switch=switch))
    env = {**os.environ, "NUMBA_CACHE_DIR": str(tmp_path / "numba"), "TOYSTAR_CACHE_DIR": str(tmp_path / "toystar")}
    for out in ("cold", "warm"):
        subprocess.run([sys.executable, "-m", "toystar", "run", "-q", "s.toml", "-o", out], cwd=tmp_path, env=env,
                       check=True, timeout=600)
    snapshots = sorted(p.name for p in (tmp_path / "cold").glob("*.hdf5"))
    assert len(snapshots) == 6 and snapshots == sorted(p.name for p in (tmp_path / "warm").glob("*.hdf5"))
    for name in snapshots:
        cold, warm = datasets(tmp_path / "cold" / name), datasets(tmp_path / "warm" / name)
        assert sorted(cold) == sorted(warm) and "PartType0/Acceleration" in cold
        for key in cold:
            assert np.array_equal(cold[key], warm[key]), (name, key)


PRECOMPILE_THE_LIST_BUILD = """import numpy as np
from toystar.neighbours.verlet_build import build_verlet_list
build_verlet_list(np.random.default_rng(0).random((1000, 3)), 0.25)
"""


@pytest.mark.slow
def test_a_run_does_not_depend_on_what_the_cache_held_before_it(tmp_path):
    """Issue 34 (10): the Cullen-Dehnen collision run first in a fresh cache, and in
    another fresh cache after a process that only built a neighbour list (which compiles
    and caches the list build's loops, so the run loads them instead of compiling them),
    give the same snapshots, dataset for dataset. (They differed in 17 datasets,
    Acceleration by 4.4e-16: the shear limiter's x ** 2 in the density pass ran numba's
    shared power helper, compiled without fastmath where the list build's x ** 2 had
    been compiled first in the process, with it where the list build came from the cache.)"""
    (tmp_path / "s.toml").write_text(COLLISION.format(h="0.2", switch="cullen-dehnen")
                                     .replace("t_end = 0.2", "t_end = 0.1"))
    (tmp_path / "pre.py").write_text(PRECOMPILE_THE_LIST_BUILD)
    for out, steps in (("first", ()), ("after", (["pre.py"],))):
        env = {**os.environ, "NUMBA_CACHE_DIR": str(tmp_path / out / "numba"),
               "TOYSTAR_CACHE_DIR": str(tmp_path / out / "toystar")}
        for args in (*steps, ["-m", "toystar", "run", "-q", "s.toml", "-o", f"{out}/run"]):
            subprocess.run([sys.executable, *args], cwd=tmp_path, env=env, check=True, timeout=600)
    snapshots = sorted(p.name for p in (tmp_path / "first" / "run").glob("*.hdf5"))
    assert len(snapshots) == 4
    for name in snapshots:
        first, after = datasets(tmp_path / "first" / "run" / name), datasets(tmp_path / "after" / "run" / name)
        assert sorted(first) == sorted(after)
        for key in first:
            assert np.array_equal(first[key], after[key]), (name, key)


def _integer_powers_in_fastmath_functions():
    """(file:line, function) of every x ** n (n an integer) in a function of the package
    compiled with fastmath."""
    found = []
    for path in sorted((Path(toystar.__file__).parent).rglob("*.py")):
        for node in ast.walk(ast.parse(path.read_text())):
            if not isinstance(node, ast.FunctionDef) or not any(
                    isinstance(d, ast.Call) and any(k.arg == "fastmath" for k in d.keywords)
                    for d in node.decorator_list):
                continue
            for sub in ast.walk(node):
                if (isinstance(sub, ast.BinOp) and isinstance(sub.op, ast.Pow) and isinstance(sub.right, ast.Constant)
                        and isinstance(sub.right.value, int)):
                    found.append(f"{path.name}:{sub.lineno} {node.name}")
    return found


def test_no_function_compiled_with_fastmath_raises_to_an_integer_power():
    """Issue 34 (10): numba compiles x ** n into a helper shared by every function of
    the process, under the fastmath flags of the first that needed it, so a loop's
    round-off depended on what was compiled (not loaded from the cache) before it: the
    fastmath code writes products (toystar/compile/__init__.py)."""
    assert _integer_powers_in_fastmath_functions() == []
