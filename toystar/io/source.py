"""The source code of this toystar: its files and their digest.

Every run records the digest (summary.json ``source_digest``, the snapshots'
``Parameters/code_source_sha256``), so ``toystar bundle`` can tell whether the code it
packs is the code that made the results.
"""

import hashlib
from functools import lru_cache
from pathlib import Path

PACKAGE_DIR = Path(__file__).resolve().parent.parent
# beside the package in a source checkout (pip install -e .), absent from a wheel install
PROJECT_FILES = ("mk_ini.py", "pyproject.toml")


def package_files():
    """[(name inside the project, path)] of the toystar package: its modules and the
    built-in scenes, sorted."""
    files = [p for p in PACKAGE_DIR.rglob("*")
             if p.is_file() and p.suffix in (".py", ".toml") and "__pycache__" not in p.parts]
    return sorted((str(p.relative_to(PACKAGE_DIR.parent)), p) for p in files)


def project_files():
    """[(name, path)] of the project files beside the package that exist (mk_ini.py,
    pyproject.toml)."""
    return [(name, PACKAGE_DIR.parent / name) for name in PROJECT_FILES
            if (PACKAGE_DIR.parent / name).is_file()]


def digest_on_disk():
    """sha256 (hex) over the package files' names and contents as they are on disk now."""
    digest = hashlib.sha256()
    for name, path in package_files():
        digest.update(name.encode() + b"\0" + path.read_bytes() + b"\0")
    return digest.hexdigest()


@lru_cache(maxsize=1)
def source_digest():
    """The digest of the code this process runs: taken once, at the first call (a
    run's first snapshot), so editing the files during a run does not change it."""
    return digest_on_disk()
