"""The Phantom peer row (benchmarks/phantom_peer.py, phantom_build.py): optional,
one line without a Phantom tree; the user's tree is never changed; the build cache
must be private; with a tree (TOYSTAR_PHANTOM_SRC, and TOYSTAR_PHANTOM_CACHE for a
cache other than the default) and gfortran, the same problem at N = 100."""

import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "benchmarks"))

PHANTOM_SRC = os.environ.get("TOYSTAR_PHANTOM_SRC")
needs_tree = pytest.mark.skipif(not PHANTOM_SRC, reason="no Phantom tree (TOYSTAR_PHANTOM_SRC)")
needs_gfortran = pytest.mark.skipif(shutil.which("gfortran") is None, reason="no gfortran")


def test_without_a_phantom_tree_the_row_is_one_line_and_exit_0():
    done = subprocess.run([sys.executable, str(ROOT / "benchmarks" / "phantom_peer.py")], capture_output=True,
                          text=True, cwd=ROOT)
    assert done.returncode == 0, done.stderr
    assert done.stdout == "phantom_peer.py: no Phantom source tree given (--phantom-src DIR): no Phantom row\n"
    assert done.stderr == ""


@needs_gfortran
def test_a_folder_that_is_not_a_phantom_tree_is_refused_in_one_line(tmp_path):
    done = subprocess.run([sys.executable, str(ROOT / "benchmarks" / "phantom_peer.py"), "--phantom-src",
                           str(tmp_path)], capture_output=True, text=True, cwd=ROOT)
    assert done.returncode == 1
    assert done.stderr == (f"phantom_peer.py: --phantom-src: {tmp_path} is not a Phantom source tree "
                           "(no build/Makefile)\n")


def test_the_build_cache_must_be_private_and_not_a_link(tmp_path):
    from phantom_build import BuildError, private_folder

    made = private_folder(tmp_path / "cache")
    assert os.lstat(made).st_mode & 0o777 == 0o700
    shared = tmp_path / "shared-cache"
    shared.mkdir()
    shared.chmod(0o770)
    with pytest.raises(BuildError, match="must be yours and private"):
        private_folder(shared)
    (tmp_path / "link").symlink_to(made)
    with pytest.raises(BuildError, match="not a folder"):
        private_folder(tmp_path / "link")


@needs_tree
def test_the_changes_apply_to_a_copy_and_leave_the_tree_alone(tmp_path):
    """Also from a read-only tree: the copy is made writable, the tree is not touched."""
    from phantom_build import apply_changes, scratch_copy, tree_digest

    src = shutil.copytree(PHANTOM_SRC, tmp_path / "src", symlinks=True)
    for path in [src, *src.rglob("*")]:
        if not path.is_symlink():
            path.chmod(path.stat().st_mode & ~0o222)
    before = tree_digest(src)
    copy = scratch_copy(src, tmp_path / "phantom")
    assert all(p.is_symlink() or p.stat().st_mode & 0o200 for p in copy.rglob("*"))
    apply_changes(copy)
    force = (copy / "src/main/externalforces.f90").read_text()
    assert "fextxi = -toystar_lambda*xi" in force and "if (r2 <= 0.25)" not in force
    assert (copy / "src/setup/setup_toystar_peer.f90").is_file()
    assert tree_digest(copy) != before and tree_digest(src) == before
    for path in [src, *src.rglob("*")]:  # so that tmp_path can be removed
        if not path.is_symlink():
            path.chmod(path.stat().st_mode | 0o200)


@pytest.mark.slow
@needs_tree
@needs_gfortran
def test_phantom_and_toystar_are_the_same_problem_at_n_100(capsys):
    """Built once (minutes) into the cache, then seconds: Phantom's h solves toystar's
    density equation to the dumps' single precision, the densities agree to toystar's
    stopping test, the energies to t = 0.1 closely (measured 1.4e-7, 1.6e-4, 6e-6)."""
    from phantom_peer import main

    cache = os.environ.get("TOYSTAR_PHANTOM_CACHE")  # else the default cache
    out = main(["--phantom-src", PHANTOM_SRC, "--sizes", "100", "--t-end", "0.1", "--check-only",
                *(["--phantom-cache", cache] if cache else [])])
    (check,) = out["checks"]
    assert check["phantom_h_solves_toystar_density"] < 1e-6
    assert check["density_agreement_t0"] < 1e-3
    assert check["mechanical_energy_agreement"] < 1e-4 and check["total_energy_agreement"] < 1e-4
    assert check["phantom_steps"] == check["toystar_steps"] == 10
